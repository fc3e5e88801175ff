<!-- A Menagerie-style arm with a two-claw hand, written for the tests (isstrack_pin's own file).
     The arm: 3 hinges (yaw; shoulder with ref = 20 deg; elbow about an unaligned axis through an
     anchor off the body origin), <default> classes setting joint damping and armature and geom
     masses, link 1 weighed (group 3) and drawn (group 2) by a mesh only, position servos
     (kp = 200, kv = 20) on every arm joint. The hand: two claws whose knuckles are coupled by
     a joint equality and a tendon (driven by the claw actuator) and whose tips have springs;
     no name says finger, gripper, hand or jaw, so it is the couplings that make them hand
     joints. A free target body stands beside the robot. -->
<mujoco model="arm_with_hand">
  <compiler angle="degree" meshdir="meshes" autolimits="true"/>
  <option gravity="0 0 -9.81" integrator="implicitfast"/>
  <default>
    <default class="arm">
      <joint damping="2" armature="0.05" range="-170 170"/>
      <geom type="capsule" size="0.04" mass="1.5" rgba="0.95 0.5 0.1 1"/>
      <position kp="200" kv="20" ctrlrange="-3 3" forcerange="-80 80"/>
      <default class="visual">
        <geom type="mesh" contype="0" conaffinity="0" group="2" mass="0" rgba="0.85 0.85 0.9 1"/>
      </default>
    </default>
    <default class="claw">
      <joint damping="0.1" range="0 45"/>
      <geom type="box" size="0.03 0.01 0.01" mass="0.05" rgba="0.2 0.2 0.2 1"/>
      <default class="tip">
        <joint stiffness="0.5" springref="5" range="-20 20"/>
      </default>
    </default>
  </default>
  <asset>
    <mesh name="link1" file="link1.obj"/>
  </asset>
  <worldbody>
    <geom name="floor" type="plane" size="2 2 0.1"/>
    <body name="base" childclass="arm">
      <geom type="cylinder" size="0.08 0.05" mass="3"/>
      <body name="link1" pos="0 0 0.1">
        <joint name="yaw" axis="0 0 1"/>
        <geom name="link1_collision" type="mesh" mesh="link1" mass="2" group="3"/>
        <geom name="link1_visual" class="visual" mesh="link1"/>
        <body name="link2" pos="0 0 0.3">
          <joint name="shoulder" axis="0 1 0" ref="20"/>
          <geom fromto="0 0 0 0.4 0 0"/>
          <body name="link3" pos="0.4 0 0" euler="0 0 30">
            <joint name="elbow" axis="0 1 1" pos="0 0 0.02"/>
            <geom fromto="0 0 0 0.3 0 0" mass="1"/>
            <body name="tool" pos="0.3 0 0">
              <geom type="sphere" size="0.03" mass="0.2"/>
              <body name="left_claw" pos="0 0.02 0" childclass="claw">
                <joint name="left_knuckle" axis="1 0 0"/>
                <geom pos="0.03 0 0"/>
                <body name="left_tip" pos="0.06 0 0" childclass="tip">
                  <joint name="left_tip" axis="1 0 0"/>
                  <geom pos="0.02 0 0"/>
                </body>
              </body>
              <body name="right_claw" pos="0 -0.02 0" childclass="claw">
                <joint name="right_knuckle" axis="-1 0 0"/>
                <geom pos="0.03 0 0"/>
                <body name="right_tip" pos="0.06 0 0" childclass="tip">
                  <joint name="right_tip" axis="-1 0 0"/>
                  <geom pos="0.02 0 0"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
    <body name="target" pos="1 0 0.5">
      <freejoint/>
      <geom type="sphere" size="0.05" mass="0.1" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <equality>
    <joint name="claws" joint1="left_knuckle" joint2="right_knuckle" polycoef="0 1 0 0 0"/>
  </equality>
  <tendon>
    <fixed name="split">
      <joint joint="left_knuckle" coef="0.5"/>
      <joint joint="right_knuckle" coef="0.5"/>
    </fixed>
  </tendon>
  <actuator>
    <position class="arm" name="yaw" joint="yaw"/>
    <position class="arm" name="shoulder" joint="shoulder"/>
    <position class="arm" name="elbow" joint="elbow"/>
    <general name="claw" tendon="split" ctrlrange="0 45" gainprm="10" biasprm="0 -10 -1"/>
  </actuator>
</mujoco>
