<mujoco model="mjslew_paper">
  <compiler angle="radian" inertiafromgeom="false"/>

  <option timestep="0.00104" gravity="0 0 0">
    <flag contact="disable"/>
  </option>

  <worldbody>
    <body name="hub" pos="-0.0280562 0 0">
      <inertial pos="0 0 0" mass="494.412" diaginertia="139.649 139.649 279.298"/>
      <joint name="hub_x" type="slide" axis="1 0 0"/>
      <joint name="hub_y" type="slide" axis="0 1 0"/>
      <joint name="hub_theta"/>
      <geom name="hub_disk" size="1.06284 0.036576" type="cylinder" rgba="0.55 0.6 0.7 1"/>
      <site name="hub"/>
      <site name="cm" pos="0.0280562 0 0"/>
      <body name="beam_root" pos="1.06284 0 0">
        <inertial pos="0.1143 0 0" mass="0.0923794" diaginertia="4.02297e-07 0.000402297 0.000402297"/>
        <geom size="0.073152 0.1143" pos="0.1143 0 0" quat="0.707107 0 -0.707107 0" type="capsule" rgba="0.85 0.55 0.2 1"/>
        <body name="link_1" pos="0.2286 0 0">
          <inertial pos="0.2286 0 0" mass="0.184759" diaginertia="3.21837e-06 0.00321837 0.00321837"/>
          <joint name="joint_1" stiffness="671.879"/>
          <geom size="0.073152 0.2286" pos="0.2286 0 0" quat="0.707107 0 -0.707107 0" type="capsule" rgba="0.85 0.55 0.2 1"/>
          <body name="link_2" pos="0.4572 0 0">
            <inertial pos="0.2286 0 0" mass="0.184759" diaginertia="3.21837e-06 0.00321837 0.00321837"/>
            <joint name="joint_2" stiffness="661.636"/>
            <geom size="0.073152 0.2286" pos="0.2286 0 0" quat="0.707107 0 -0.707107 0" type="capsule" rgba="0.85 0.55 0.2 1"/>
            <body name="link_3" pos="0.4572 0 0">
              <inertial pos="0.2286 0 0" mass="0.184759" diaginertia="3.21837e-06 0.00321837 0.00321837"/>
              <joint name="joint_3" stiffness="638.471"/>
              <geom size="0.073152 0.2286" pos="0.2286 0 0" quat="0.707107 0 -0.707107 0" type="capsule" rgba="0.85 0.55 0.2 1"/>
              <body name="link_4" pos="0.4572 0 0">
                <inertial pos="0.2286 0 0" mass="0.184759" diaginertia="3.21837e-06 0.00321837 0.00321837"/>
                <joint name="joint_4" stiffness="658.379"/>
                <geom size="0.073152 0.2286" pos="0.2286 0 0" quat="0.707107 0 -0.707107 0" type="capsule" rgba="0.85 0.55 0.2 1"/>
                <body name="link_5" pos="0.4572 0 0">
                  <inertial pos="0.2286 0 0" mass="0.184759" diaginertia="3.21837e-06 0.00321837 0.00321837"/>
                  <joint name="joint_5" stiffness="640.071"/>
                  <geom size="0.073152 0.2286" pos="0.2286 0 0" quat="0.707107 0 -0.707107 0" type="capsule" rgba="0.85 0.55 0.2 1"/>
                  <body name="link_6" pos="0.4572 0 0">
                    <inertial pos="0.2286 0 0" mass="0.184759" diaginertia="3.21837e-06 0.00321837 0.00321837"/>
                    <joint name="joint_6" stiffness="650.972"/>
                    <geom size="0.073152 0.2286" pos="0.2286 0 0" quat="0.707107 0 -0.707107 0" type="capsule" rgba="0.85 0.55 0.2 1"/>
                    <body name="link_7" pos="0.4572 0 0">
                      <inertial pos="0.2286 0 0" mass="0.184759" diaginertia="3.21837e-06 0.00321837 0.00321837"/>
                      <joint name="joint_7" stiffness="644.022"/>
                      <geom size="0.073152 0.2286" pos="0.2286 0 0" quat="0.707107 0 -0.707107 0" type="capsule" rgba="0.85 0.55 0.2 1"/>
                      <body name="link_8" pos="0.4572 0 0">
                        <inertial pos="0.2286 0 0" mass="0.184759" diaginertia="3.21837e-06 0.00321837 0.00321837"/>
                        <joint name="joint_8" stiffness="646.351"/>
                        <geom size="0.073152 0.2286" pos="0.2286 0 0" quat="0.707107 0 -0.707107 0" type="capsule" rgba="0.85 0.55 0.2 1"/>
                        <body name="link_9" pos="0.4572 0 0">
                          <inertial pos="0.2286 0 0" mass="0.184759" diaginertia="3.21837e-06 0.00321837 0.00321837"/>
                          <joint name="joint_9" stiffness="647.988"/>
                          <geom size="0.073152 0.2286" pos="0.2286 0 0" quat="0.707107 0 -0.707107 0" type="capsule" rgba="0.85 0.55 0.2 1"/>
                          <body name="link_10" pos="0.4572 0 0">
                            <inertial pos="0.2286 0 0" mass="0.184759" diaginertia="3.21837e-06 0.00321837 0.00321837"/>
                            <joint name="joint_10" stiffness="642.51"/>
                            <geom size="0.073152 0.2286" pos="0.2286 0 0" quat="0.707107 0 -0.707107 0" type="capsule" rgba="0.85 0.55 0.2 1"/>
                            <body name="link_11" pos="0.4572 0 0">
                              <inertial pos="0.2286 0 0" mass="0.184759" diaginertia="3.21837e-06 0.00321837 0.00321837"/>
                              <joint name="joint_11" stiffness="651.592"/>
                              <geom size="0.073152 0.2286" pos="0.2286 0 0" quat="0.707107 0 -0.707107 0" type="capsule" rgba="0.85 0.55 0.2 1"/>
                              <body name="link_12" pos="0.4572 0 0">
                                <inertial pos="0.2286 0 0" mass="0.184759" diaginertia="3.21837e-06 0.00321837 0.00321837"/>
                                <joint name="joint_12" stiffness="638.31"/>
                                <geom size="0.073152 0.2286" pos="0.2286 0 0" quat="0.707107 0 -0.707107 0" type="capsule" rgba="0.85 0.55 0.2 1"/>
                                <body name="link_13" pos="0.4572 0 0">
                                  <inertial pos="0.2286 0 0" mass="0.184759" diaginertia="3.21837e-06 0.00321837 0.00321837"/>
                                  <joint name="joint_13" stiffness="651.576"/>
                                  <geom size="0.073152 0.2286" pos="0.2286 0 0" quat="0.707107 0 -0.707107 0" type="capsule" rgba="0.85 0.55 0.2 1"/>
                                  <body name="link_14" pos="0.4572 0 0">
                                    <inertial pos="0.2286 0 0" mass="0.184759" diaginertia="3.21837e-06 0.00321837 0.00321837"/>
                                    <joint name="joint_14" stiffness="624.367"/>
                                    <geom size="0.073152 0.2286" pos="0.2286 0 0" quat="0.707107 0 -0.707107 0" type="capsule" rgba="0.85 0.55 0.2 1"/>
                                    <body name="link_15" pos="0.4572 0 0">
                                      <inertial pos="0.2286 0 0" mass="0.184759" diaginertia="3.21837e-06 0.00321837 0.00321837"/>
                                      <joint name="joint_15" stiffness="619.607"/>
                                      <geom size="0.073152 0.2286" pos="0.2286 0 0" quat="0.707107 0 -0.707107 0" type="capsule" rgba="0.85 0.55 0.2 1"/>
                                      <body name="link_16" pos="0.4572 0 0">
                                        <inertial pos="0.1143 0 0" mass="0.0923794" diaginertia="4.02297e-07 0.000402297 0.000402297"/>
                                        <joint name="joint_16" stiffness="654.07"/>
                                        <geom size="0.073152 0.1143" pos="0.1143 0 0" quat="0.707107 0 -0.707107 0" type="capsule" rgba="0.85 0.55 0.2 1"/>
                                        <site name="tip" pos="0.2286 0 0"/>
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
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <tendon>
    <fixed name="tip_angle" springlength="0">
      <joint joint="hub_theta" coef="1"/>
      <joint joint="joint_1" coef="1"/>
      <joint joint="joint_2" coef="1"/>
      <joint joint="joint_3" coef="1"/>
      <joint joint="joint_4" coef="1"/>
      <joint joint="joint_5" coef="1"/>
      <joint joint="joint_6" coef="1"/>
      <joint joint="joint_7" coef="1"/>
      <joint joint="joint_8" coef="1"/>
      <joint joint="joint_9" coef="1"/>
      <joint joint="joint_10" coef="1"/>
      <joint joint="joint_11" coef="1"/>
      <joint joint="joint_12" coef="1"/>
      <joint joint="joint_13" coef="1"/>
      <joint joint="joint_14" coef="1"/>
      <joint joint="joint_15" coef="1"/>
      <joint joint="joint_16" coef="1"/>
    </fixed>
    <fixed name="damp_1" damping="1.79433" springlength="0">
      <joint joint="joint_1" coef="1"/>
      <joint joint="joint_2" coef="0.827987"/>
      <joint joint="joint_3" coef="0.685827"/>
      <joint joint="joint_4" coef="0.567445"/>
      <joint joint="joint_5" coef="0.466561"/>
      <joint joint="joint_6" coef="0.379682"/>
      <joint joint="joint_7" coef="0.304523"/>
      <joint joint="joint_8" coef="0.239543"/>
      <joint joint="joint_9" coef="0.183652"/>
      <joint joint="joint_10" coef="0.136068"/>
      <joint joint="joint_11" coef="0.0962161"/>
      <joint joint="joint_12" coef="0.063668"/>
      <joint joint="joint_13" coef="0.0380936"/>
      <joint joint="joint_14" coef="0.0192288"/>
      <joint joint="joint_15" coef="0.00684958"/>
      <joint joint="joint_16" coef="0.00075304"/>
    </fixed>
    <fixed name="damp_2" damping="0.12075" springlength="0">
      <joint joint="joint_2" coef="1"/>
      <joint joint="joint_3" coef="1.11312"/>
      <joint joint="joint_4" coef="1.04253"/>
      <joint joint="joint_5" coef="0.939973"/>
      <joint joint="joint_6" coef="0.821571"/>
      <joint joint="joint_7" coef="0.699674"/>
      <joint joint="joint_8" coef="0.580137"/>
      <joint joint="joint_9" coef="0.466581"/>
      <joint joint="joint_10" coef="0.361445"/>
      <joint joint="joint_11" coef="0.266618"/>
      <joint joint="joint_12" coef="0.183739"/>
      <joint joint="joint_13" coef="0.114351"/>
      <joint joint="joint_14" coef="0.0599852"/>
      <joint joint="joint_15" coef="0.0221886"/>
      <joint joint="joint_16" coef="0.00253153"/>
    </fixed>
    <fixed name="damp_3" damping="0.0787987" springlength="0">
      <joint joint="joint_3" coef="1"/>
      <joint joint="joint_4" coef="1.0805"/>
      <joint joint="joint_5" coef="0.979634"/>
      <joint joint="joint_6" coef="0.869731"/>
      <joint joint="joint_7" coef="0.750401"/>
      <joint joint="joint_8" coef="0.629749"/>
      <joint joint="joint_9" coef="0.512019"/>
      <joint joint="joint_10" coef="0.400624"/>
      <joint joint="joint_11" coef="0.298261"/>
      <joint joint="joint_12" coef="0.207325"/>
      <joint joint="joint_13" coef="0.130076"/>
      <joint joint="joint_14" coef="0.0687545"/>
      <joint joint="joint_15" coef="0.025615"/>
      <joint joint="joint_16" coef="0.0029422"/>
    </fixed>
    <fixed name="damp_4" damping="0.0734652" springlength="0">
      <joint joint="joint_4" coef="1"/>
      <joint joint="joint_5" coef="1.03936"/>
      <joint joint="joint_6" coef="0.915591"/>
      <joint joint="joint_7" coef="0.79555"/>
      <joint joint="joint_8" coef="0.671417"/>
      <joint joint="joint_9" coef="0.549324"/>
      <joint joint="joint_10" coef="0.432462"/>
      <joint joint="joint_11" coef="0.32391"/>
      <joint joint="joint_12" coef="0.226463"/>
      <joint joint="joint_13" coef="0.142875"/>
      <joint joint="joint_14" coef="0.0759177"/>
      <joint joint="joint_15" coef="0.0284242"/>
      <joint joint="joint_16" coef="0.00328005"/>
    </fixed>
    <fixed name="damp_5" damping="0.0712547" springlength="0">
      <joint joint="joint_5" coef="1"/>
      <joint joint="joint_6" coef="1.02161"/>
      <joint joint="joint_7" coef="0.87833"/>
      <joint joint="joint_8" coef="0.744298"/>
      <joint joint="joint_9" coef="0.610822"/>
      <joint joint="joint_10" coef="0.482858"/>
      <joint joint="joint_11" coef="0.36321"/>
      <joint joint="joint_12" coef="0.255066"/>
      <joint joint="joint_13" coef="0.161627"/>
      <joint joint="joint_14" coef="0.0862492"/>
      <joint joint="joint_15" coef="0.0324236"/>
      <joint joint="joint_16" coef="0.00375579"/>
    </fixed>
    <fixed name="damp_6" damping="0.0695572" springlength="0">
      <joint joint="joint_6" coef="1"/>
      <joint joint="joint_7" coef="0.997862"/>
      <joint joint="joint_8" coef="0.836513"/>
      <joint joint="joint_9" coef="0.689563"/>
      <joint joint="joint_10" coef="0.54665"/>
      <joint joint="joint_11" coef="0.412783"/>
      <joint joint="joint_12" coef="0.291054"/>
      <joint joint="joint_13" coef="0.185212"/>
      <joint joint="joint_14" coef="0.099249"/>
      <joint joint="joint_15" coef="0.0374613"/>
      <joint joint="joint_16" coef="0.00435571"/>
    </fixed>
    <fixed name="damp_7" damping="0.0682297" springlength="0">
      <joint joint="joint_7" coef="1"/>
      <joint joint="joint_8" coef="0.98065"/>
      <joint joint="joint_9" coef="0.800496"/>
      <joint joint="joint_10" coef="0.638002"/>
      <joint joint="joint_11" coef="0.48343"/>
      <joint joint="joint_12" coef="0.342403"/>
      <joint joint="joint_13" coef="0.218891"/>
      <joint joint="joint_14" coef="0.117847"/>
      <joint joint="joint_15" coef="0.0446825"/>
      <joint joint="joint_16" coef="0.00521737"/>
    </fixed>
    <fixed name="damp_8" damping="0.0667962" springlength="0">
      <joint joint="joint_8" coef="1"/>
      <joint joint="joint_9" coef="0.958694"/>
      <joint joint="joint_10" coef="0.75712"/>
      <joint joint="joint_11" coef="0.577715"/>
      <joint joint="joint_12" coef="0.411169"/>
      <joint joint="joint_13" coef="0.264387"/>
      <joint joint="joint_14" coef="0.143157"/>
      <joint joint="joint_15" coef="0.054586"/>
      <joint joint="joint_16" coef="0.00640706"/>
    </fixed>
    <fixed name="damp_9" damping="0.0652891" springlength="0">
      <joint joint="joint_9" coef="1"/>
      <joint joint="joint_10" coef="0.932592"/>
      <joint joint="joint_11" coef="0.706315"/>
      <joint joint="joint_12" coef="0.507463"/>
      <joint joint="joint_13" coef="0.32845"/>
      <joint joint="joint_14" coef="0.1792"/>
      <joint joint="joint_15" coef="0.0688231"/>
      <joint joint="joint_16" coef="0.00813379"/>
    </fixed>
    <fixed name="damp_10" damping="0.0633802" springlength="0">
      <joint joint="joint_10" coef="1"/>
      <joint joint="joint_11" coef="0.902697"/>
      <joint joint="joint_12" coef="0.64428"/>
      <joint joint="joint_13" coef="0.422008"/>
      <joint joint="joint_14" coef="0.232331"/>
      <joint joint="joint_15" coef="0.0901267"/>
      <joint joint="joint_16" coef="0.0107436"/>
    </fixed>
    <fixed name="damp_11" damping="0.0610813" springlength="0">
      <joint joint="joint_11" coef="1"/>
      <joint joint="joint_12" coef="0.856032"/>
      <joint joint="joint_13" coef="0.558542"/>
      <joint joint="joint_14" coef="0.312837"/>
      <joint joint="joint_15" coef="0.122818"/>
      <joint joint="joint_16" coef="0.0148386"/>
    </fixed>
    <fixed name="damp_12" damping="0.0577908" springlength="0">
      <joint joint="joint_12" coef="1"/>
      <joint joint="joint_13" coef="0.798808"/>
      <joint joint="joint_14" coef="0.446608"/>
      <joint joint="joint_15" coef="0.179401"/>
      <joint joint="joint_16" coef="0.0219495"/>
    </fixed>
    <fixed name="damp_13" damping="0.053353" springlength="0">
      <joint joint="joint_13" coef="1"/>
      <joint joint="joint_14" coef="0.696784"/>
      <joint joint="joint_15" coef="0.280733"/>
      <joint joint="joint_16" coef="0.0359837"/>
    </fixed>
    <fixed name="damp_14" damping="0.0459902" springlength="0">
      <joint joint="joint_14" coef="1"/>
      <joint joint="joint_15" coef="0.535989"/>
      <joint joint="joint_16" coef="0.0676852"/>
    </fixed>
    <fixed name="damp_15" damping="0.0341333" springlength="0">
      <joint joint="joint_15" coef="1"/>
      <joint joint="joint_16" coef="0.212565"/>
    </fixed>
    <fixed name="damp_16" damping="0.0123129" springlength="0">
      <joint joint="joint_16" coef="1"/>
    </fixed>
  </tendon>

  <actuator>
    <general name="T1" site="cm"/>
    <general name="T2" site="cm" gear="0 1"/>
    <general name="T3" site="hub" gear="0 0 0 0 0 1"/>
  </actuator>

  <sensor>
    <jointpos joint="hub_x" name="hub_x_pos"/>
    <jointvel joint="hub_x" name="hub_x_vel"/>
    <jointpos joint="hub_y" name="hub_y_pos"/>
    <jointvel joint="hub_y" name="hub_y_vel"/>
    <jointpos joint="hub_theta" name="hub_theta_pos"/>
    <jointvel joint="hub_theta" name="hub_theta_vel"/>
    <framepos objtype="site" objname="cm" name="cm_pos"/>
    <framelinvel objtype="site" objname="cm" name="cm_vel"/>
    <framepos objtype="site" objname="tip" reftype="site" refname="hub" name="tip_pos_hub"/>
    <clock name="clock"/>

    <tendonpos tendon="tip_angle" name="tip_ang"/>

    <tendonvel tendon="tip_angle" name="tip_rate"/>
  </sensor>
</mujoco>
