<!-- MJCF test arm in radians with default classes, a free joint on the root body, an
     unlimited slide (limited="false" despite its range) and a joint coupling (MJCF's
     mimic joint). Used by tests/test_mjcf.py. -->
<mujoco model="mjcf_arm_radians">
  <compiler angle="radian"/>
  <default>
    <joint damping="0.7" armature="0.02"/>
    <default class="wrist">
      <joint frictionloss="0.11" damping="0.2"/>
    </default>
  </default>
  <worldbody>
    <body name="base">
      <freejoint name="float"/>
      <inertial pos="0 0 0" mass="2" diaginertia="0.01 0.01 0.01"/>
      <body name="link1" pos="0 0 0.1">
        <joint name="j1" type="hinge" axis="0 0 1" range="-1 1"/>
        <inertial pos="0.1 0 0" mass="1.5" diaginertia="0.01 0.02 0.025"/>
        <body name="link2" pos="0.2 0 0" childclass="wrist">
          <joint name="j2" type="hinge" axis="0 1 0"/>
          <inertial pos="0.1 0 0" mass="0.8" diaginertia="0.004 0.006 0.007"/>
          <body name="link3" pos="0.2 0 0">
            <joint name="j3" type="slide" axis="1 0 0" range="-0.05 0.1" limited="false"/>
            <inertial pos="0 0 0" mass="0.3" diaginertia="0.001 0.001 0.001"/>
            <body name="link4" pos="0.2 0 0">
              <joint name="j4" type="hinge" axis="1 0 0" range="-2 2"/>
              <geom type="sphere" size="0.03" mass="0.2"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <equality>
    <joint joint1="j4" joint2="j1" polycoef="0 1 0 0 0"/>
  </equality>
</mujoco>
