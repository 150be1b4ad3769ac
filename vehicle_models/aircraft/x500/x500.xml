<?xml version="1.0"?>
<!--
  Holybro X500-class quadrotor for froshe-flight (our own model, not JSBSim's F450).

  Sources of the constants (PX4-gazebo-models, models/x500_base/model.sdf and
  models/x500/model.sdf, the model PX4 SITL flies as "gz_x500"):
    mass         2.0 kg base_link + 4 x 0.016077 kg rotor links = 2.064 kg        (x500_base)
    inertia      Ixx = Iyy = 0.021667, Izz = 0.04 kg m^2 (base_link)              (x500_base)
    rotors       at (+-0.174, +-0.174, 0.06) m from the base link                 (x500_base)
    spin         rotor_0 front-right CCW, rotor_1 rear-left CCW,
                 rotor_2 front-left CW,  rotor_3 rear-right CW (seen from above)  (x500)
    motor        motorConstant 8.54858e-06 N/(rad/s)^2, maxRotVelocity 1000 rad/s,
                 momentConstant 0.016 m, timeConstantUp 0.0125 s,
                 timeConstantDown 0.025 s, rotorDragCoefficient 8.06428e-05       (x500)
  Rotor numbering follows PX4's quad-X (motor 1..4 = rotor 0..3 here).
  Frames: JSBSim's structural frame is x aft, y right, z up; the body frame is FRD.
  Initial conditions are set in code (froshe_flight.dynamics), not in an init file.
-->
<fdm_config name="x500" version="2.0" release="BETA"
            xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
            xsi:noNamespaceSchemaLocation="http://jsbsim.sourceforge.net/JSBSim.xsd">

  <fileheader>
    <author>froshe-flight</author>
    <description>Holybro X500-class quadrotor (PX4 gz_x500 figures)</description>
  </fileheader>

  <metrics>
    <!-- Reference figures: the aerodynamics section is empty, so these only satisfy the loader. -->
    <wingarea unit="M2">0.06</wingarea>
    <wingspan unit="M">0.49</wingspan>
    <chord unit="M">0.12</chord>
    <htailarea unit="M2">0</htailarea>
    <htailarm unit="M">0</htailarm>
    <vtailarea unit="M2">0</vtailarea>
    <vtailarm unit="M">0</vtailarm>
    <location name="AERORP" unit="M"><x>0</x><y>0</y><z>0</z></location>
    <!-- The eye point sits at the CG, so the pilot accelerations are those an IMU at the CG reads. -->
    <location name="EYEPOINT" unit="M"><x>0</x><y>0</y><z>0</z></location>
    <location name="VRP" unit="M"><x>0</x><y>0</y><z>0</z></location>
  </metrics>

  <mass_balance>
    <!-- Airframe + rotors 2.064 kg; inertia of the base link (rotor links add < 1 %). -->
    <ixx unit="KG*M2">0.021667</ixx>
    <iyy unit="KG*M2">0.021667</iyy>
    <izz unit="KG*M2">0.04</izz>
    <emptywt unit="KG">2.064</emptywt>
    <location name="CG" unit="M"><x>0</x><y>0</y><z>0</z></location>
  </mass_balance>

  <ground_reactions>
    <!-- Four landing-gear feet 0.20 m below the CG (X500 V2 gear), stiff enough to rest a few
         millimetres deep, damped near critically; high friction so it does not slide. -->
    <contact type="STRUCTURE" name="FOOT_FR">
      <location unit="M"><x>-0.12</x><y>0.12</y><z>-0.20</z></location>
      <static_friction>0.9</static_friction><dynamic_friction>0.7</dynamic_friction>
      <spring_coeff unit="N/M">800</spring_coeff>
      <damping_coeff unit="N/M/SEC">40</damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="FOOT_RL">
      <location unit="M"><x>0.12</x><y>-0.12</y><z>-0.20</z></location>
      <static_friction>0.9</static_friction><dynamic_friction>0.7</dynamic_friction>
      <spring_coeff unit="N/M">800</spring_coeff>
      <damping_coeff unit="N/M/SEC">40</damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="FOOT_FL">
      <location unit="M"><x>-0.12</x><y>-0.12</y><z>-0.20</z></location>
      <static_friction>0.9</static_friction><dynamic_friction>0.7</dynamic_friction>
      <spring_coeff unit="N/M">800</spring_coeff>
      <damping_coeff unit="N/M/SEC">40</damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="FOOT_RR">
      <location unit="M"><x>0.12</x><y>0.12</y><z>-0.20</z></location>
      <static_friction>0.9</static_friction><dynamic_friction>0.7</dynamic_friction>
      <spring_coeff unit="N/M">800</spring_coeff>
      <damping_coeff unit="N/M/SEC">40</damping_coeff>
    </contact>
  </ground_reactions>

  <system name="x500 rotor constants">
    <!-- All from PX4-gazebo-models models/x500/model.sdf, MulticopterMotorModel. -->
    <property value="8.54858e-06">rotor/kf-N_per_rad2_sec2</property>  <!-- motorConstant -->
    <property value="0.016">rotor/km-m</property>                      <!-- momentConstant -->
    <property value="1000">rotor/omega-max-rad_sec</property>          <!-- maxRotVelocity -->
    <property value="0.0125">rotor/tau-up-s</property>                 <!-- timeConstantUp -->
    <property value="0.025">rotor/tau-down-s</property>                <!-- timeConstantDown -->
    <property value="8.06428e-05">rotor/drag-coefficient</property>    <!-- rotorDragCoefficient -->
    <!-- +1: CCW seen from above, reaction torque +yaw (FRD); -1: CW. -->
    <property value="1">rotor/spin[0]</property>
    <property value="1">rotor/spin[1]</property>
    <property value="-1">rotor/spin[2]</property>
    <property value="-1">rotor/spin[3]</property>
    <!-- The four rotor speed commands, rad/s, from the ESC outputs (clipped to 0..omega-max). -->
    <property value="0">fcs/esc-cmd-rad_sec[0]</property>
    <property value="0">fcs/esc-cmd-rad_sec[1]</property>
    <property value="0">fcs/esc-cmd-rad_sec[2]</property>
    <property value="0">fcs/esc-cmd-rad_sec[3]</property>
  </system>

  <system file="quadrotor_rotors"/>

  <aerodynamics>
    <!-- Frame drag, D = qbar * CdA with CdA = 0.01 m^2 (0.1076 ft^2): an estimate for a 0.5 m
         open frame, small beside the rotor drag above it; no lift, no aerodynamic moments. -->
    <axis name="DRAG">
      <function name="aero/force/frame-drag-lbs">
        <product><property>aero/qbar-psf</property><value>0.1076</value></product>
      </function>
    </axis>
    <axis name="ROLL">
      <function name="aero/moment/none-lbsft"><value>0</value></function>
    </axis>
  </aerodynamics>

  <external_reactions>
    <!-- rotor 0, front-right: body (+0.174, +0.174) m FRD; structural frame is x aft, y right, z up -->
    <force name="rotor-0-thrust" frame="BODY" unit="LBS">
      <function><property>fcs/rotor-0/thrust-lbs</property></function>
      <location unit="M"><x>-0.174</x><y>0.174</y><z>0.060</z></location>
      <direction><x>0</x><y>0</y><z>-1</z></direction>
    </force>
    <moment name="rotor-0-reaction" frame="BODY" unit="LBSFT">
      <function><property>fcs/rotor-0/reaction-torque-lbsft</property></function>
      <direction><x>0</x><y>0</y><z>1</z></direction>
    </moment>
    <!-- rotor 1, rear-left: body (-0.174, -0.174) m FRD; structural frame is x aft, y right, z up -->
    <force name="rotor-1-thrust" frame="BODY" unit="LBS">
      <function><property>fcs/rotor-1/thrust-lbs</property></function>
      <location unit="M"><x>0.174</x><y>-0.174</y><z>0.060</z></location>
      <direction><x>0</x><y>0</y><z>-1</z></direction>
    </force>
    <moment name="rotor-1-reaction" frame="BODY" unit="LBSFT">
      <function><property>fcs/rotor-1/reaction-torque-lbsft</property></function>
      <direction><x>0</x><y>0</y><z>1</z></direction>
    </moment>
    <!-- rotor 2, front-left: body (+0.174, -0.174) m FRD; structural frame is x aft, y right, z up -->
    <force name="rotor-2-thrust" frame="BODY" unit="LBS">
      <function><property>fcs/rotor-2/thrust-lbs</property></function>
      <location unit="M"><x>-0.174</x><y>-0.174</y><z>0.060</z></location>
      <direction><x>0</x><y>0</y><z>-1</z></direction>
    </force>
    <moment name="rotor-2-reaction" frame="BODY" unit="LBSFT">
      <function><property>fcs/rotor-2/reaction-torque-lbsft</property></function>
      <direction><x>0</x><y>0</y><z>1</z></direction>
    </moment>
    <!-- rotor 3, rear-right: body (-0.174, +0.174) m FRD; structural frame is x aft, y right, z up -->
    <force name="rotor-3-thrust" frame="BODY" unit="LBS">
      <function><property>fcs/rotor-3/thrust-lbs</property></function>
      <location unit="M"><x>0.174</x><y>0.174</y><z>0.060</z></location>
      <direction><x>0</x><y>0</y><z>-1</z></direction>
    </force>
    <moment name="rotor-3-reaction" frame="BODY" unit="LBSFT">
      <function><property>fcs/rotor-3/reaction-torque-lbsft</property></function>
      <direction><x>0</x><y>0</y><z>1</z></direction>
    </moment>
    <force name="rotor-drag-x" frame="BODY" unit="LBS">
      <function><property>fcs/rotor-drag/x-lbs</property></function>
      <location unit="M"><x>0</x><y>0</y><z>0.060</z></location>
      <direction><x>1</x><y>0</y><z>0</z></direction>
    </force>
    <force name="rotor-drag-y" frame="BODY" unit="LBS">
      <function><property>fcs/rotor-drag/y-lbs</property></function>
      <location unit="M"><x>0</x><y>0</y><z>0.060</z></location>
      <direction><x>0</x><y>1</y><z>0</z></direction>
    </force>
  </external_reactions>
</fdm_config>
