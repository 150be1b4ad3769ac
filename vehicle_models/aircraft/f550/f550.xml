<?xml version="1.0"?>
<!--
  DJI F550-class hexacopter (hex-X, six rotors of alternating spin) for froshe-flight.

  Figures of the MRS UAV system's f550 model, the one the FroShe paper simulated:
    mass            2.3 kg
    arm length      0.27 m (rotor at 30, 90, ..., 330 deg clockwise from the nose)
    thrust          1.2216e-7 * rpm^2 N  =  1.113966e-5 * omega^2 N (omega in rad/s)
    reaction torque 0.07 m x thrust (km = 0.07 m)
    motor lag       first order, 0.03 s up and down
    propeller       radius 0.11 m (enters only the rotor drag below)
  Not published there, and chosen here (say so when you compare):
    omega_max       820 rad/s (7830 rpm): thrust-to-weight 2.0, hover at 50 % thrust
    rotor drag      Gazebo's rotorDragCoefficient scaled by propeller area (0.11/0.127)^2
    inertia         derived from a mass distribution: a 1.5 kg central body as a solid
                    cylinder (r 0.10 m, h 0.10 m) plus 0.8 kg of arms and motors as six
                    point masses at 0.27 m:
                      Ixx = Iyy = 1.5*(3*0.1^2 + 0.1^2)/12 + (0.8/6)*0.27^2*3 = 0.03416 kg m^2
                      Izz = 1.5*0.1^2/2 + 0.8*0.27^2                         = 0.06582 kg m^2
  Spin: CCW at 30, 150 and 270 deg, CW at 90, 210 and 330 deg (PX4 hexa-X order differs;
  the control allocation reads positions and spins from this file, so the order is free).
  Frames: JSBSim's structural frame is x aft, y right, z up; the body frame is FRD.
-->
<fdm_config name="f550" version="2.0" release="BETA"
            xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
            xsi:noNamespaceSchemaLocation="http://jsbsim.sourceforge.net/JSBSim.xsd">

  <fileheader>
    <author>froshe-flight</author>
    <description>DJI F550-class hexacopter (MRS UAV system f550 figures)</description>
  </fileheader>

  <metrics>
    <wingarea unit="M2">0.08</wingarea>
    <wingspan unit="M">0.55</wingspan>
    <chord unit="M">0.15</chord>
    <htailarea unit="M2">0</htailarea>
    <htailarm unit="M">0</htailarm>
    <vtailarea unit="M2">0</vtailarea>
    <vtailarm unit="M">0</vtailarm>
    <location name="AERORP" unit="M"><x>0</x><y>0</y><z>0</z></location>
    <location name="EYEPOINT" unit="M"><x>0</x><y>0</y><z>0</z></location>
    <location name="VRP" unit="M"><x>0</x><y>0</y><z>0</z></location>
  </metrics>

  <mass_balance>
    <ixx unit="KG*M2">0.03416</ixx>
    <iyy unit="KG*M2">0.03416</iyy>
    <izz unit="KG*M2">0.06582</izz>
    <emptywt unit="KG">2.3</emptywt>
    <location name="CG" unit="M"><x>0</x><y>0</y><z>0</z></location>
  </mass_balance>

  <ground_reactions>
    <!-- Four landing-gear feet 0.20 m below the CG (F550 tall gear), stiff enough to rest a few
         millimetres deep, damped near critically; high friction so it does not slide. -->
    <contact type="STRUCTURE" name="FOOT_FR">
      <location unit="M"><x>-0.15</x><y>0.15</y><z>-0.20</z></location>
      <static_friction>0.9</static_friction><dynamic_friction>0.7</dynamic_friction>
      <spring_coeff unit="N/M">800</spring_coeff>
      <damping_coeff unit="N/M/SEC">40</damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="FOOT_RL">
      <location unit="M"><x>0.15</x><y>-0.15</y><z>-0.20</z></location>
      <static_friction>0.9</static_friction><dynamic_friction>0.7</dynamic_friction>
      <spring_coeff unit="N/M">800</spring_coeff>
      <damping_coeff unit="N/M/SEC">40</damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="FOOT_FL">
      <location unit="M"><x>-0.15</x><y>-0.15</y><z>-0.20</z></location>
      <static_friction>0.9</static_friction><dynamic_friction>0.7</dynamic_friction>
      <spring_coeff unit="N/M">800</spring_coeff>
      <damping_coeff unit="N/M/SEC">40</damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="FOOT_RR">
      <location unit="M"><x>0.15</x><y>0.15</y><z>-0.20</z></location>
      <static_friction>0.9</static_friction><dynamic_friction>0.7</dynamic_friction>
      <spring_coeff unit="N/M">800</spring_coeff>
      <damping_coeff unit="N/M/SEC">40</damping_coeff>
    </contact>
  </ground_reactions>

  <system name="f550 rotor constants">
    <property value="1.113966e-05">rotor/kf-N_per_rad2_sec2</property>  <!-- 1.2216e-7 N/rpm^2 -->
    <property value="0.07">rotor/km-m</property>
    <property value="820">rotor/omega-max-rad_sec</property>
    <property value="0.03">rotor/tau-up-s</property>
    <property value="0.03">rotor/tau-down-s</property>
    <property value="6.04e-05">rotor/drag-coefficient</property>
    <property value="1">rotor/spin[0]</property>
    <property value="-1">rotor/spin[1]</property>
    <property value="1">rotor/spin[2]</property>
    <property value="-1">rotor/spin[3]</property>
    <property value="1">rotor/spin[4]</property>
    <property value="-1">rotor/spin[5]</property>
    <property value="0">fcs/esc-cmd-rad_sec[0]</property>
    <property value="0">fcs/esc-cmd-rad_sec[1]</property>
    <property value="0">fcs/esc-cmd-rad_sec[2]</property>
    <property value="0">fcs/esc-cmd-rad_sec[3]</property>
    <property value="0">fcs/esc-cmd-rad_sec[4]</property>
    <property value="0">fcs/esc-cmd-rad_sec[5]</property>
  </system>

  <system file="hexarotor_rotors"/>

  <aerodynamics>
    <!-- Frame drag, D = qbar * CdA with CdA = 0.01 m^2 (0.1076 ft^2): an estimate for a 0.55 m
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
    <!-- rotor 0 at 30 deg clockwise from the nose: body (+0.2338, +0.1350) m FRD -->
    <force name="rotor-0-thrust" frame="BODY" unit="LBS">
      <function><property>fcs/rotor-0/thrust-lbs</property></function>
      <location unit="M"><x>-0.2338</x><y>0.1350</y><z>0.050</z></location>
      <direction><x>0</x><y>0</y><z>-1</z></direction>
    </force>
    <moment name="rotor-0-reaction" frame="BODY" unit="LBSFT">
      <function><property>fcs/rotor-0/reaction-torque-lbsft</property></function>
      <direction><x>0</x><y>0</y><z>1</z></direction>
    </moment>
    <!-- rotor 1 at 90 deg clockwise from the nose: body (+0.0000, +0.2700) m FRD -->
    <force name="rotor-1-thrust" frame="BODY" unit="LBS">
      <function><property>fcs/rotor-1/thrust-lbs</property></function>
      <location unit="M"><x>-0.0000</x><y>0.2700</y><z>0.050</z></location>
      <direction><x>0</x><y>0</y><z>-1</z></direction>
    </force>
    <moment name="rotor-1-reaction" frame="BODY" unit="LBSFT">
      <function><property>fcs/rotor-1/reaction-torque-lbsft</property></function>
      <direction><x>0</x><y>0</y><z>1</z></direction>
    </moment>
    <!-- rotor 2 at 150 deg clockwise from the nose: body (-0.2338, +0.1350) m FRD -->
    <force name="rotor-2-thrust" frame="BODY" unit="LBS">
      <function><property>fcs/rotor-2/thrust-lbs</property></function>
      <location unit="M"><x>0.2338</x><y>0.1350</y><z>0.050</z></location>
      <direction><x>0</x><y>0</y><z>-1</z></direction>
    </force>
    <moment name="rotor-2-reaction" frame="BODY" unit="LBSFT">
      <function><property>fcs/rotor-2/reaction-torque-lbsft</property></function>
      <direction><x>0</x><y>0</y><z>1</z></direction>
    </moment>
    <!-- rotor 3 at 210 deg clockwise from the nose: body (-0.2338, -0.1350) m FRD -->
    <force name="rotor-3-thrust" frame="BODY" unit="LBS">
      <function><property>fcs/rotor-3/thrust-lbs</property></function>
      <location unit="M"><x>0.2338</x><y>-0.1350</y><z>0.050</z></location>
      <direction><x>0</x><y>0</y><z>-1</z></direction>
    </force>
    <moment name="rotor-3-reaction" frame="BODY" unit="LBSFT">
      <function><property>fcs/rotor-3/reaction-torque-lbsft</property></function>
      <direction><x>0</x><y>0</y><z>1</z></direction>
    </moment>
    <!-- rotor 4 at 270 deg clockwise from the nose: body (-0.0000, -0.2700) m FRD -->
    <force name="rotor-4-thrust" frame="BODY" unit="LBS">
      <function><property>fcs/rotor-4/thrust-lbs</property></function>
      <location unit="M"><x>0.0000</x><y>-0.2700</y><z>0.050</z></location>
      <direction><x>0</x><y>0</y><z>-1</z></direction>
    </force>
    <moment name="rotor-4-reaction" frame="BODY" unit="LBSFT">
      <function><property>fcs/rotor-4/reaction-torque-lbsft</property></function>
      <direction><x>0</x><y>0</y><z>1</z></direction>
    </moment>
    <!-- rotor 5 at 330 deg clockwise from the nose: body (+0.2338, -0.1350) m FRD -->
    <force name="rotor-5-thrust" frame="BODY" unit="LBS">
      <function><property>fcs/rotor-5/thrust-lbs</property></function>
      <location unit="M"><x>-0.2338</x><y>-0.1350</y><z>0.050</z></location>
      <direction><x>0</x><y>0</y><z>-1</z></direction>
    </force>
    <moment name="rotor-5-reaction" frame="BODY" unit="LBSFT">
      <function><property>fcs/rotor-5/reaction-torque-lbsft</property></function>
      <direction><x>0</x><y>0</y><z>1</z></direction>
    </moment>
    <force name="rotor-drag-x" frame="BODY" unit="LBS">
      <function><property>fcs/rotor-drag/x-lbs</property></function>
      <location unit="M"><x>0</x><y>0</y><z>0.050</z></location>
      <direction><x>1</x><y>0</y><z>0</z></direction>
    </force>
    <force name="rotor-drag-y" frame="BODY" unit="LBS">
      <function><property>fcs/rotor-drag/y-lbs</property></function>
      <location unit="M"><x>0</x><y>0</y><z>0.050</z></location>
      <direction><x>0</x><y>1</y><z>0</z></direction>
    </force>
  </external_reactions>
</fdm_config>
