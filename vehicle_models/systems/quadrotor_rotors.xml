<?xml version="1.0"?>
<!--
  Four rotors of a quadrotor, modelled as PX4's Gazebo MulticopterMotorModel does
  (PX4-gazebo-models, plugin "MulticopterMotorModel", motorType velocity):

    omega_cmd = clip(esc-cmd-rad_sec, 0, omega_max)              the ESC output is a rotor speed:
                PX4's gz bridge sends SIM_GZ_EC_MIN + (MAX - MIN) * u armed (idle at MIN
                for u = 0), SIM_GZ_EC_DIS (0) disarmed; the rotor takes it as rad/s
    omega     = first-order lag of omega_cmd, time constant tau_up when spinning up,
                tau_down when spinning down (lag_filter with a switched coefficient)
    thrust    = kf * omega^2                                     along body -z at the rotor
    torque    = spin * km * thrust                               reaction about body z (FRD)
    drag      = -c_drag * sum(|omega|) * v_body_xy              rotor (induced) drag

  Every number lives in the aircraft file (rotor/* properties) so this channel set is shared
  by any four-rotor airframe. Units: JSBSim works in lbf and lbf*ft, converted here only.
-->
<system name="quadrotor rotors">

  <channel name="rotor 0 (front-right)">
    <pure_gain name="fcs/rotor-0/omega-cmd-rad_sec">
      <input>fcs/esc-cmd-rad_sec[0]</input>
      <gain>1</gain>
      <clipto><min>0</min><max>rotor/omega-max-rad_sec</max></clipto>
    </pure_gain>
    <fcs_function name="fcs/rotor-0/lag-c1-hz">
      <function><ifthen>
        <gt><property>fcs/rotor-0/omega-cmd-rad_sec</property><property>fcs/rotor-0/omega-rad_sec</property></gt>
        <quotient><value>1</value><property>rotor/tau-up-s</property></quotient>
        <quotient><value>1</value><property>rotor/tau-down-s</property></quotient>
      </ifthen></function>
    </fcs_function>
    <lag_filter name="fcs/rotor-0/omega-rad_sec">
      <input>fcs/rotor-0/omega-cmd-rad_sec</input>
      <c1>fcs/rotor-0/lag-c1-hz</c1>
    </lag_filter>
    <fcs_function name="fcs/rotor-0/thrust-lbs">
      <function><product>
        <property>rotor/kf-N_per_rad2_sec2</property>
        <pow><property>fcs/rotor-0/omega-rad_sec</property><value>2</value></pow>
        <value>0.22480894</value>
      </product></function>
    </fcs_function>
    <fcs_function name="fcs/rotor-0/reaction-torque-lbsft">
      <function><product>
        <property>rotor/spin[0]</property>
        <property>rotor/km-m</property>
        <property>fcs/rotor-0/thrust-lbs</property>
        <value>3.28083990</value>
      </product></function>
    </fcs_function>
  </channel>
  <channel name="rotor 1 (rear-left)">
    <pure_gain name="fcs/rotor-1/omega-cmd-rad_sec">
      <input>fcs/esc-cmd-rad_sec[1]</input>
      <gain>1</gain>
      <clipto><min>0</min><max>rotor/omega-max-rad_sec</max></clipto>
    </pure_gain>
    <fcs_function name="fcs/rotor-1/lag-c1-hz">
      <function><ifthen>
        <gt><property>fcs/rotor-1/omega-cmd-rad_sec</property><property>fcs/rotor-1/omega-rad_sec</property></gt>
        <quotient><value>1</value><property>rotor/tau-up-s</property></quotient>
        <quotient><value>1</value><property>rotor/tau-down-s</property></quotient>
      </ifthen></function>
    </fcs_function>
    <lag_filter name="fcs/rotor-1/omega-rad_sec">
      <input>fcs/rotor-1/omega-cmd-rad_sec</input>
      <c1>fcs/rotor-1/lag-c1-hz</c1>
    </lag_filter>
    <fcs_function name="fcs/rotor-1/thrust-lbs">
      <function><product>
        <property>rotor/kf-N_per_rad2_sec2</property>
        <pow><property>fcs/rotor-1/omega-rad_sec</property><value>2</value></pow>
        <value>0.22480894</value>
      </product></function>
    </fcs_function>
    <fcs_function name="fcs/rotor-1/reaction-torque-lbsft">
      <function><product>
        <property>rotor/spin[1]</property>
        <property>rotor/km-m</property>
        <property>fcs/rotor-1/thrust-lbs</property>
        <value>3.28083990</value>
      </product></function>
    </fcs_function>
  </channel>
  <channel name="rotor 2 (front-left)">
    <pure_gain name="fcs/rotor-2/omega-cmd-rad_sec">
      <input>fcs/esc-cmd-rad_sec[2]</input>
      <gain>1</gain>
      <clipto><min>0</min><max>rotor/omega-max-rad_sec</max></clipto>
    </pure_gain>
    <fcs_function name="fcs/rotor-2/lag-c1-hz">
      <function><ifthen>
        <gt><property>fcs/rotor-2/omega-cmd-rad_sec</property><property>fcs/rotor-2/omega-rad_sec</property></gt>
        <quotient><value>1</value><property>rotor/tau-up-s</property></quotient>
        <quotient><value>1</value><property>rotor/tau-down-s</property></quotient>
      </ifthen></function>
    </fcs_function>
    <lag_filter name="fcs/rotor-2/omega-rad_sec">
      <input>fcs/rotor-2/omega-cmd-rad_sec</input>
      <c1>fcs/rotor-2/lag-c1-hz</c1>
    </lag_filter>
    <fcs_function name="fcs/rotor-2/thrust-lbs">
      <function><product>
        <property>rotor/kf-N_per_rad2_sec2</property>
        <pow><property>fcs/rotor-2/omega-rad_sec</property><value>2</value></pow>
        <value>0.22480894</value>
      </product></function>
    </fcs_function>
    <fcs_function name="fcs/rotor-2/reaction-torque-lbsft">
      <function><product>
        <property>rotor/spin[2]</property>
        <property>rotor/km-m</property>
        <property>fcs/rotor-2/thrust-lbs</property>
        <value>3.28083990</value>
      </product></function>
    </fcs_function>
  </channel>
  <channel name="rotor 3 (rear-right)">
    <pure_gain name="fcs/rotor-3/omega-cmd-rad_sec">
      <input>fcs/esc-cmd-rad_sec[3]</input>
      <gain>1</gain>
      <clipto><min>0</min><max>rotor/omega-max-rad_sec</max></clipto>
    </pure_gain>
    <fcs_function name="fcs/rotor-3/lag-c1-hz">
      <function><ifthen>
        <gt><property>fcs/rotor-3/omega-cmd-rad_sec</property><property>fcs/rotor-3/omega-rad_sec</property></gt>
        <quotient><value>1</value><property>rotor/tau-up-s</property></quotient>
        <quotient><value>1</value><property>rotor/tau-down-s</property></quotient>
      </ifthen></function>
    </fcs_function>
    <lag_filter name="fcs/rotor-3/omega-rad_sec">
      <input>fcs/rotor-3/omega-cmd-rad_sec</input>
      <c1>fcs/rotor-3/lag-c1-hz</c1>
    </lag_filter>
    <fcs_function name="fcs/rotor-3/thrust-lbs">
      <function><product>
        <property>rotor/kf-N_per_rad2_sec2</property>
        <pow><property>fcs/rotor-3/omega-rad_sec</property><value>2</value></pow>
        <value>0.22480894</value>
      </product></function>
    </fcs_function>
    <fcs_function name="fcs/rotor-3/reaction-torque-lbsft">
      <function><product>
        <property>rotor/spin[3]</property>
        <property>rotor/km-m</property>
        <property>fcs/rotor-3/thrust-lbs</property>
        <value>3.28083990</value>
      </product></function>
    </fcs_function>
  </channel>
  <channel name="rotor drag">
    <fcs_function name="fcs/rotor-drag/omega-sum-rad_sec">
      <function><sum>
        <property>fcs/rotor-0/omega-rad_sec</property>
        <property>fcs/rotor-1/omega-rad_sec</property>
        <property>fcs/rotor-2/omega-rad_sec</property>
        <property>fcs/rotor-3/omega-rad_sec</property>
      </sum></function>
    </fcs_function>
    <!-- N = c [N s/m per rad/s] * sum(omega) * v [m/s]; lbf = N * 0.2248089; m/s = ft/s * 0.3048 -->
    <fcs_function name="fcs/rotor-drag/x-lbs">
      <function><product>
        <value>-0.06852176</value>
        <property>rotor/drag-coefficient</property>
        <property>fcs/rotor-drag/omega-sum-rad_sec</property>
        <property>velocities/u-aero-fps</property>
      </product></function>
    </fcs_function>
    <fcs_function name="fcs/rotor-drag/y-lbs">
      <function><product>
        <value>-0.06852176</value>
        <property>rotor/drag-coefficient</property>
        <property>fcs/rotor-drag/omega-sum-rad_sec</property>
        <property>velocities/v-aero-fps</property>
      </product></function>
    </fcs_function>
  </channel>
</system>
