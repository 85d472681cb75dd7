<!-- A 4-joint test arm in MJCF with angles in degrees (the MJCF default): hinge ranges
     and body euler angles are degrees, the slide range is metres. Unaligned axes, offset
     centres of mass and a full inertia tensor, so the dynamics are not trivial. Used by
     tests/test_mjcf.py (known values, and MuJoCo's Euler integrator as a cross-check). -->
<mujoco model="mjcf_arm_degrees">
  <compiler angle="degree" autolimits="true"/>
  <option timestep="0.001" integrator="Euler"/>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1"/>
    <body name="link1" pos="0 0 0.1">
      <joint name="shoulder" type="hinge" axis="0 0 1" range="-170 170" damping="0.3"
             frictionloss="0.2" armature="0.05"/>
      <inertial pos="0.1 0.01 0" mass="1.5" fullinertia="0.01 0.02 0.025 0.001 -0.002 0.0005"/>
      <geom type="capsule" fromto="0 0 0 0.2 0 0" size="0.02"/>
      <body name="link2" pos="0.2 0 0" euler="0 0 30">
        <joint name="elbow" type="hinge" axis="0 0.6 0.8" range="-45 120" damping="0.1"
               frictionloss="0.05" armature="0.01"/>
        <inertial pos="0.1 0 0.02" mass="0.8" diaginertia="0.004 0.006 0.007"/>
        <geom type="capsule" fromto="0 0 0 0.2 0 0" size="0.015"/>
        <body name="link3" pos="0.2 0 0" euler="90 0 0">
          <joint name="slide" type="slide" axis="1 0 0" range="-0.05 0.1" damping="2.0"
                 armature="0.2"/>
          <inertial pos="0.02 0 0" mass="0.3" diaginertia="0.001 0.0012 0.0009"/>
          <body name="link4" pos="0.05 0 0">
            <joint name="wrist" type="hinge" axis="1 0 0"/>
            <inertial pos="0 0.03 0.01" mass="0.2" diaginertia="0.0002 0.0003 0.00025"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
