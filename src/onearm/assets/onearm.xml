<!--
onearm: a one-armed crawler. Every number that matters is here, with its source.

Units: SI (m, kg, s, N, rad in the compiled model; the file writes angles in degrees).
Frames: world z up; chassis x forward, y left. The arm is off-centre (to the right) so
pulling on it also turns the robot: heading change is a real quantity.

Motion comes only from contact forces: the chassis has a free joint, the rear wheels
are passive (unpowered, with axle friction), the front rests on a low-friction ball
caster. The only actuators are the two arm servos.

Servo convention (read by robots/sim/physics.py, documented in docs/simulator.md):
servo angle (deg, 0..180) = joint angle (deg) + 90, so joint range -90..90 deg is the
servo's 180 deg travel (paper Table 1). Shoulder joint 0 = upper arm horizontal,
forward; positive = arm rotates down/back. Elbow joint 0 = forearm in line with the
upper arm; positive = forearm bends down.
-->
<mujoco model="onearm">
  <compiler angle="degree" autolimits="true"/>

  <!-- 0.25 ms semi-implicit Euler steps while the tip is near the floor, one 2 ms RK4 step
       while it is clear of it (robots/sim/physics.py AIR_TICKS, AIR_INTEGRATOR): the
       contacts (the tip planted and dragged, stick and slip) converge with the step, the
       smooth swing in the air with RK4's order (bench/sim_timestep.py, docs/simulator.md
       "The physics step"). Contacts use solref time constant 6 ms
       (robots/sim/params.py: contact_timeconst_s), so the tip sinks < 0.2 mm at rest. -->
  <option timestep="0.00025" integrator="Euler" cone="elliptic" impratio="10"/>

  <default>
    <!-- Parts collide only with the floor (group 1 contype 1, floor conaffinity 1):
         the arm may sweep past the bracket without self-collision. -->
    <geom contype="0" conaffinity="0" condim="3" rgba=".75 .75 .8 1"/>
    <default class="contact">
      <geom contype="1" conaffinity="0"/>
    </default>
    <default class="servo">
      <!-- The SG90's output shaft (joint "shoulder"/"elbow"): the geared motor and the
           potentiometer. range: a stop tab on the output gear, 12 deg past the 180 deg
           of commanded travel (estimate: the servo's pot reads 0..180, the tab sits a
           little beyond; the ends of the commanded travel are held by the motor, not by
           a stop). armature: reflected rotor inertia, rotor ~1e-8 kg m^2 x gear ratio
           ~140^2 = 2e-4 kg m^2 (estimate for a 6 mm micro motor). damping: viscous
           gear losses (estimate). frictionloss: Coulomb gear friction of the plastic
           train, 0.01 N m = 6 % of stall (estimate; sets how hard back-driving is).
           All four are written per robot by robots/sim/physics.py (params.py). -->
      <joint type="hinge" axis="0 1 0" range="-102 102" armature="0.0002" damping="0.001"
             frictionloss="0.01"/>
      <!-- The SG90 (TowerPro datasheet, at 4.8 V): stall 1.8 kg cm = 0.1765 N m,
           no-load 0.10 s/60 deg = 10.47 rad/s, both at the horn: robots/sim/physics.py
           (motor_line) writes the motor's own line, those figures plus the gear
           losses above, so the horn delivers the datasheet's. The values below are
           placeholders it overwrites. MuJoCo's dcmotor derives K and R from
           nominal="V stall no_load" (K = V/w0, R = K V/stall) and gives the torque of a
           DC motor, tau = (K/R)(v - K w). input="pos": the servo's position controller.
           controller="kp ki kd slewmax Imax Vmax": kp 2 N m/rad (full drive beyond
           5 deg of error, estimate); kd = K^2/R = stall/w0 = 0.01686 N m s/rad cancels
           the controller's back-EMF compensation so the drive voltage is
           (R/K) kp (target - angle), a voltage-mode proportional servo; Vmax = the
           supply voltage (set by robots/sim/params.py), so tau <= stall (V/4.8)
           (1 - w/w0(V)). The deadband is applied in robots/sim/physics.py. -->
      <dcmotor nominal="4.8 0.1765 10.472" input="pos" controller="2.0 0 0.016855 0 0 4.8"
               ctrlrange="-1.5707963267948966 1.5707963267948966"/>
    </default>
    <default class="play">
      <!-- Backlash of the plastic gear train: free play of the arm on the output shaft,
           range +-half the backlash (set by robots/sim/params.py; 1 deg nominal,
           estimate for plastic micro-servo gears). solreflimit: the teeth meet as a stop
           that gives about 1.2 deg more under the servo's stall torque (4 ms; MuJoCo's
           default 20 ms let the link swing 20 deg past the play's end on a light arm). -->
      <joint type="hinge" axis="0 1 0" range="-0.5 0.5" damping="0.0001" solreflimit="0.004 1"/>
    </default>
  </default>

  <worldbody>
    <light pos="0 0 1.5" dir="0 0 -1" directional="true"/>
    <!-- Floor: friction 0.01 so each contact takes the part's own coefficient
         (MuJoCo combines friction by the max of the two geoms). -->
    <geom name="floor" type="plane" size="5 5 0.1" contype="0" conaffinity="1"
          friction="0.01 0.005 0.0001" rgba=".9 .9 .85 1"/>

    <!-- Chassis origin: centre of the base plate at axle height (wheel radius). -->
    <body name="chassis" pos="0 0 0.033">
      <freejoint name="root"/>
      <!-- Base plate, acrylic robot-chassis kit plate 16 x 10 cm, ~80 g (kit spec). -->
      <geom name="plate" type="box" size="0.08 0.05 0.0025" pos="0 0 0.005" mass="0.080"/>
      <!-- Power bank, 5 V 2.1 A (paper Table 1), ~200 g for a 5000 mAh bank. -->
      <geom name="powerbank" type="box" size="0.045 0.035 0.011" pos="-0.02 0 0.019"
            mass="0.200" rgba=".2 .2 .25 1"/>
      <!-- Raspberry Pi 3 Model B (paper Table 1): 45 g (Raspberry Pi product brief). -->
      <geom name="pi" type="box" size="0.043 0.028 0.008" pos="-0.015 0 0.038"
            mass="0.045" rgba=".1 .5 .2 1"/>
      <!-- 9 V battery for the servos (paper Table 1): ~45 g (alkaline 9 V, datasheet). -->
      <geom name="battery9v" type="box" size="0.013 0.024 0.0085" pos="0.05 0.025 0.016"
            mass="0.045" rgba=".6 .4 .1 1"/>
      <!-- Shoulder servo (TowerPro SG90, datasheet 9 g) + its bracket (~6 g, estimate for
           a printed/aluminium bracket) at the front right, screwed on turned with the arm's
           plane (1 cm behind the shoulder axis along it). -->
      <geom name="shoulder_servo" type="box" size="0.006 0.016 0.011" pos="0.0853 -0.0274 0.062"
            euler="0 0 -15" mass="0.015" rgba=".1 .2 .6 1"/>
      <!-- MPU6050 breakout, on the Pi, level, axes = chassis axes. -->
      <site name="imu" pos="-0.015 0 0.048" size="0.005" type="box" rgba="1 0 0 1"/>

      <!-- Passive rear wheels (kit wheels, radius 33 mm, rubber tyre friction 1.0,
           ~15 g each). frictionloss on the axle: free-running kit wheels stop within
           a few mm once nobody pushes (and a still arm leaves the robot still). -->
      <body name="wheel_left" pos="-0.055 0.062 0">
        <joint name="wheel_left" type="hinge" axis="0 1 0" damping="0.0005" frictionloss="0.002"/>
        <geom name="wheel_left" class="contact" type="cylinder" size="0.033 0.0065" zaxis="0 1 0" mass="0.015"
              friction="1.0 0.005 0.0001" rgba=".15 .15 .15 1"/>
      </body>
      <body name="wheel_right" pos="-0.055 -0.062 0">
        <joint name="wheel_right" type="hinge" axis="0 1 0" damping="0.0005" frictionloss="0.002"/>
        <geom name="wheel_right" class="contact" type="cylinder" size="0.033 0.0065" zaxis="0 1 0" mass="0.015"
              friction="1.0 0.005 0.0001" rgba=".15 .15 .15 1"/>
      </body>
      <!-- Front ball caster: a steel ball in a plastic cup, modelled as a sliding sphere
           with friction 0.15 (rolling-ball caster, effective coefficient, estimated). -->
      <geom name="caster" class="contact" type="sphere" size="0.012" pos="0.06 0 -0.021"
            mass="0.008" friction="0.15 0.005 0.0001" rgba=".7 .7 .7 1"/>

      <!-- The arm: shoulder axis at the front, 3 cm right of centre, 9.5 cm above ground,
           its plane of motion turned 15 deg to the right about the vertical (the default
           build; the simulator writes a robot config's [geometry] over these, from
           robots/sim/params.py GEOMETRY). Bodies "upper_arm" and "forearm" are the servos'
           output gears and horns (~1 g, SG90 horn) at the shoulder and elbow axes; each
           link ("*_link") rides on its gear through the gear train's backlash (a "play"
           joint). -->
      <body name="upper_arm" pos="0.095 -0.03 0.062" euler="0 0 -15">
        <joint name="shoulder" class="servo"/>
        <geom name="shoulder_horn" type="cylinder" size="0.006 0.002" zaxis="0 1 0" mass="0.001"/>
        <body name="upper_arm_link">
          <joint name="shoulder_play" class="play"/>
          <!-- Arm link, 7 cm (estimated, 3D-printed/aluminium bracket 10 g). -->
          <geom name="upper_arm" type="capsule" fromto="0 0 0 0.07 0 0" size="0.006" mass="0.010"
                rgba=".8 .3 .2 1"/>
          <!-- Elbow servo (SG90, 9 g) fixed to the end of the upper arm. -->
          <geom name="elbow_servo" type="box" size="0.011 0.016 0.006" pos="0.07 0 0"
                mass="0.009" rgba=".1 .2 .6 1"/>
          <body name="forearm" pos="0.07 0 0">
            <joint name="elbow" class="servo"/>
            <geom name="elbow_horn" type="cylinder" size="0.006 0.002" zaxis="0 1 0" mass="0.001"/>
            <body name="forearm_link">
              <joint name="elbow_play" class="play"/>
              <!-- Forearm link, 8 cm, 8 g (estimated). -->
              <geom name="forearm" type="capsule" fromto="0 0 0 0.08 0 0" size="0.005" mass="0.008"
                    rgba=".8 .3 .2 1"/>
              <!-- Rubber tip: friction 1.2 (rubber on wood/lino, ~1.0-1.5), so the planted
                   tip grips while the wheels roll. -->
              <geom name="tip" class="contact" type="sphere" size="0.007" pos="0.08 0 0"
                    mass="0.002" friction="1.2 0.01 0.0001" rgba=".1 .1 .1 1"/>
              <site name="tip" pos="0.08 0 0" size="0.003"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <dcmotor name="shoulder" joint="shoulder" class="servo"/>
    <dcmotor name="elbow" joint="elbow" class="servo"/>
  </actuator>

  <keyframe>
    <!-- Home pose: shoulder joint -30 deg (servo 60: upper arm 30 deg above horizontal),
         elbow joint 0 (servo 90: forearm in line): tip up and clear of the ground.
         Every stroke starts and ends here (robots/stroke.py).
         qpos: chassis xyz, quat wxyz, wheel_left, wheel_right, shoulder, shoulder_play,
         elbow, elbow_play (rad). -->
    <key name="home" qpos="0 0 0.033 1 0 0 0 0 0 -0.5235987756 0 0 0"
         ctrl="-0.5235987756 0"/>
  </keyframe>
</mujoco>
