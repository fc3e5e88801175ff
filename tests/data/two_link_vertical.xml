<!-- The 2-link vertical arm of urdf/two_link_vertical.urdf written as MJCF (for the tests):
     m = 3 kg, l = 1 m, centre of mass at mid-link, J = 0.25 kg m^2, damping 1 N m s/rad,
     both joints about -y, gravity along -z. Visual geoms have contype = conaffinity = 0 and
     no mass, so MuJoCo and Pinocchio must take the inertia from <inertial> alone. -->
<mujoco model="two_link_vertical">
  <compiler angle="radian" autolimits="true"/>
  <option gravity="0 0 -9.81"/>
  <default>
    <joint damping="1.0"/>
    <geom contype="0" conaffinity="0" mass="0"/>
  </default>
  <worldbody>
    <body name="link1" pos="0 0 0">
      <joint name="joint1" type="hinge" axis="0 -1 0" range="-3.141592653589793 3.141592653589793"/>
      <inertial pos="0.5 0 0" mass="3.0" diaginertia="0.0024 0.25 0.25"/>
      <geom type="capsule" fromto="0 0 0 1 0 0" size="0.04"/>
      <body name="link2" pos="1.0 0 0">
        <joint name="joint2" type="hinge" axis="0 -1 0" range="-3.141592653589793 3.141592653589793"/>
        <inertial pos="0.5 0 0" mass="3.0" diaginertia="0.0024 0.25 0.25"/>
        <geom type="capsule" fromto="0 0 0 1 0 0" size="0.04"/>
        <body name="tool" pos="1.0 0 0"/>
      </body>
    </body>
  </worldbody>
</mujoco>
