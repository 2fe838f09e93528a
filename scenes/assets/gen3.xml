<!--
Kinova Gen3 7-DOF arm with a two-finger parallel gripper.

Kinematics (body pos/quat, joint ranges, masses) are Kinova's published
numbers, copied from shared/reference/kinova-gen3.md. Every hinge turns about
its body's local z axis. Geometry is simple on purpose: one capsule per link,
sized like the real links. This file is the single source of the robot's
numbers: the kitchen (and so every scene) includes it, and pinocchio
builds its model from it.
-->
<mujoco model="gen3">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="gen3">
      <!-- Robot geoms collide with the world (conaffinity 1) but not with
           each other: contype 2 has no bit in common with conaffinity 1. -->
      <geom contype="2" conaffinity="1" group="2" condim="3" friction="0.8 0.02 0.001"/>
      <!-- armature: reflected rotor inertia of the harmonic drives (not in
           the datasheet; 0.1 kg m^2 keeps the kp=500 wrist servo far from
           the explicit-integration stability edge at dt = 2 ms). -->
      <!-- actuatorgravcomp: the servos carry gravity compensation, as the
           real arm's do (static sag 0 instead of 4.6 mm at home). -->
      <joint axis="0 0 1" armature="0.1" damping="0.5" actuatorgravcomp="true"/>
      <default class="large">
        <!-- joints 1-4: Kinova's servo gains and torque limits -->
        <position kp="2000" kv="100" forcerange="-105 105"/>
      </default>
      <default class="small">
        <!-- joints 5-7 -->
        <position kp="500" kv="50" forcerange="-52 52"/>
      </default>
      <default class="finger">
        <!-- Two pads 85 mm apart when open; each slides 42.5 mm to close. -->
        <!-- solreflimit 4 ms: the default 20 ms lets a 40 N grip push a finger
             13 mm past its stop; 4 ms holds it within 0.5 mm. -->
        <!-- damping 50 N s/m: the gripper's damping, here rather than in its servo,
             where the physics integrates it implicitly. As the servo's velocity
             term (200 N s/m on the tendon, more than the fingers' 0.12 kg can take
             at 2 ms steps) it shook the fingers 1.3 mm each step once they
             opened off an object, and they never opened fully. Opens in 0.2 s. -->
        <joint type="slide" range="0 0.0425" armature="0.01" damping="50" solreflimit="0.004 1"/>
        <!-- Pad friction 1.0 (reference says about 0.7 for the real pads;
             torsional friction via condim 4 keeps boxes from pivoting). -->
        <geom condim="4" friction="1.0 0.02 0.001" solref="0.004 1" solimp="0.95 0.99 0.001" rgba="0.15 0.15 0.15 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <!-- Outer body at the origin: pinocchio's MJCF parser ignores the pos of
         the root body, so the arm's root must be this identity wrapper. -->
    <body name="gen3_mount" childclass="gen3">
      <body name="base_link" gravcomp="1">
        <geom name="base_link" type="cylinder" fromto="0 0 0 0 0 0.145" size="0.052" mass="1.697" rgba="0.75 0.75 0.78 1"/>
        <body name="shoulder_link" pos="0 0 0.15643" quat="0 1 0 0" gravcomp="1">
          <joint name="joint_1" limited="false"/>
          <geom name="shoulder_link" type="capsule" fromto="0 0 -0.01 0 0.005 -0.115" size="0.046" mass="1.3773" rgba="0.75 0.75 0.78 1"/>
          <body name="half_arm_1_link" pos="0 0.005375 -0.12838" quat="0.70710678 0.70710678 0 0" gravcomp="1">
            <joint name="joint_2" range="-2.24 2.24"/>
            <geom name="half_arm_1_link" type="capsule" fromto="0 -0.02 0 0 -0.195 -0.006" size="0.046" mass="1.1636" rgba="0.75 0.75 0.78 1"/>
            <body name="half_arm_2_link" pos="0 -0.21038 -0.006375" quat="0.70710678 -0.70710678 0 0" gravcomp="1">
              <joint name="joint_3" limited="false"/>
              <geom name="half_arm_2_link" type="capsule" fromto="0 0 -0.02 0 0.006 -0.195" size="0.046" mass="1.1636" rgba="0.75 0.75 0.78 1"/>
              <body name="forearm_link" pos="0 0.006375 -0.21038" quat="0.70710678 0.70710678 0 0" gravcomp="1">
                <joint name="joint_4" range="-2.57 2.57"/>
                <geom name="forearm_link" type="capsule" fromto="0 -0.02 0 0 -0.19 -0.006" size="0.04" mass="0.9302" rgba="0.75 0.75 0.78 1"/>
                <body name="spherical_wrist_1_link" pos="0 -0.20843 -0.006375" quat="0.70710678 -0.70710678 0 0" gravcomp="1">
                  <joint name="joint_5" limited="false"/>
                  <geom name="spherical_wrist_1_link" type="capsule" fromto="0 0 -0.015 0 0 -0.09" size="0.037" mass="0.6781" rgba="0.75 0.75 0.78 1"/>
                  <body name="spherical_wrist_2_link" pos="0 0.00017505 -0.10593" quat="0.70710678 0.70710678 0 0" gravcomp="1">
                    <joint name="joint_6" range="-2.09 2.09"/>
                    <!-- wrist_center: origin of the joint-6 frame, where the
                         axes of joints 5, 6 and 7 (nearly) meet. -->
                    <site name="wrist_center" size="0.008" rgba="1 0.5 0 1" group="4"/>
                    <geom name="spherical_wrist_2_link" type="capsule" fromto="0 -0.015 0 0 -0.09 0" size="0.037" mass="0.6781" rgba="0.75 0.75 0.78 1"/>
                    <body name="bracelet_link" pos="0 -0.10593 -0.00017505" quat="0.70710678 -0.70710678 0 0" gravcomp="1">
                      <joint name="joint_7" limited="false"/>
                      <geom name="bracelet_link" type="cylinder" fromto="0 0 -0.01 0 0 -0.055" size="0.038" mass="0.5" rgba="0.12 0.12 0.13 1"/>
                      <!-- flange: Kinova's tool frame without a gripper; z out of the flange. -->
                      <site name="flange" pos="0 0 -0.061525" quat="0 1 0 0" size="0.008" rgba="0 0.6 1 1" group="4"/>
                      <body name="gripper_base" pos="0 0 -0.061525" quat="0 1 0 0" gravcomp="1">
                        <!-- In the gripper frame (= flange frame): z forward out
                             of the flange, fingers close along y. -->
                        <geom name="gripper_palm" type="box" pos="0 0 0.04" size="0.022 0.048 0.04" mass="0.68" rgba="0.12 0.12 0.13 1"/>
                        <site name="pinch" pos="0 0 0.12" size="0.006" rgba="1 0 0 1" group="4"/>
                        <body name="finger_left" pos="0 0.0425 0" gravcomp="1">
                          <joint name="finger_left" class="finger" axis="0 -1 0"/>
                          <geom name="finger_left" class="finger" type="box" pos="0 0.009 0.1025" size="0.011 0.006 0.0325" mass="0.05"/>
                          <geom name="pad_left" class="finger" type="box" pos="0 0.0015 0.115" size="0.010 0.0015 0.02" mass="0.0" rgba="0.3 0.3 0.3 1"/>
                        </body>
                        <body name="finger_right" pos="0 -0.0425 0" gravcomp="1">
                          <joint name="finger_right" class="finger" axis="0 1 0"/>
                          <geom name="finger_right" class="finger" type="box" pos="0 -0.009 0.1025" size="0.011 0.006 0.0325" mass="0.05"/>
                          <geom name="pad_right" class="finger" type="box" pos="0 -0.0015 0.115" size="0.010 0.0015 0.02" mass="0.0" rgba="0.3 0.3 0.3 1"/>
                        </body>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <tendon>
    <!-- Mean closure of the two fingers, in metres (0 open, 0.0425 closed). -->
    <fixed name="grip">
      <joint joint="finger_left" coef="0.5"/>
      <joint joint="finger_right" coef="0.5"/>
    </fixed>
  </tendon>

  <equality>
    <!-- The fingers move together, as in a parallel gripper's linkage. -->
    <joint joint1="finger_left" joint2="finger_right" polycoef="0 1 0 0 0" solref="0.005 1"/>
  </equality>

  <actuator>
    <position name="joint_1" joint="joint_1" class="large"/>
    <position name="joint_2" joint="joint_2" class="large" ctrlrange="-2.24 2.24"/>
    <position name="joint_3" joint="joint_3" class="large"/>
    <position name="joint_4" joint="joint_4" class="large" ctrlrange="-2.57 2.57"/>
    <position name="joint_5" joint="joint_5" class="small"/>
    <position name="joint_6" joint="joint_6" class="small" ctrlrange="-2.09 2.09"/>
    <position name="joint_7" joint="joint_7" class="small"/>
    <!-- ctrl 0 = open, 1 = closed. An affine servo on the tendon (the mean finger
         closure): force = gain ctrl - kp closure, kp 4000 N/m (its damping is the
         finger joints'), at most 80 N on the tendon (each finger squeezes with half:
         a 40 N grip). Open drives the closure to 0; closed aims 20 mm past the
         fingers' stop (gain 4000 x 0.0625 m), so whatever the object's width the
         grip is the full 40 N, as in a force-limited parallel gripper. Without
         biastype the bias terms are ignored and "open" only removes the force:
         the fingers stayed shut. -->
    <general name="gripper" tendon="grip" ctrlrange="0 1" forcerange="-80 80" biastype="affine"
             gainprm="250" biasprm="0 -4000 0"/>
  </actuator>
</mujoco>
