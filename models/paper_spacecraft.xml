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
    <fixed name="damp_1" damping="0.0112909" springlength="0">
      <joint joint="joint_1" coef="-9.46467e-06"/>
      <joint joint="joint_2" coef="4.31933e-05"/>
      <joint joint="joint_3" coef="-0.000105261"/>
      <joint joint="joint_4" coef="0.000217703"/>
      <joint joint="joint_5" coef="-0.000432566"/>
      <joint joint="joint_6" coef="0.000851335"/>
      <joint joint="joint_7" coef="-0.00167051"/>
      <joint joint="joint_8" coef="0.00327161"/>
      <joint joint="joint_9" coef="-0.00641589"/>
      <joint joint="joint_10" coef="0.0125531"/>
      <joint joint="joint_11" coef="-0.0246364"/>
      <joint joint="joint_12" coef="0.0482003"/>
      <joint joint="joint_13" coef="-0.0947132"/>
      <joint joint="joint_14" coef="0.185941"/>
      <joint joint="joint_15" coef="-0.344225"/>
      <joint joint="joint_16" coef="0.913685"/>
    </fixed>
    <fixed name="damp_2" damping="0.0147662" springlength="0">
      <joint joint="joint_1" coef="-0.0209402"/>
      <joint joint="joint_2" coef="0.0819409"/>
      <joint joint="joint_3" coef="-0.157691"/>
      <joint joint="joint_4" coef="0.225272"/>
      <joint joint="joint_5" coef="-0.283486"/>
      <joint joint="joint_6" coef="0.328429"/>
      <joint joint="joint_7" coef="-0.358063"/>
      <joint joint="joint_8" coef="0.370695"/>
      <joint joint="joint_9" coef="-0.365709"/>
      <joint joint="joint_10" coef="0.343489"/>
      <joint joint="joint_11" coef="-0.304789"/>
      <joint joint="joint_12" coef="0.251884"/>
      <joint joint="joint_13" coef="-0.186432"/>
      <joint joint="joint_14" coef="0.111274"/>
      <joint joint="joint_15" coef="-0.0309585"/>
      <joint joint="joint_16" coef="-0.0849256"/>
    </fixed>
    <fixed name="damp_3" damping="0.0157938" springlength="0">
      <joint joint="joint_1" coef="0.0420916"/>
      <joint joint="joint_2" coef="-0.158727"/>
      <joint joint="joint_3" coef="0.283359"/>
      <joint joint="joint_4" coef="-0.353919"/>
      <joint joint="joint_5" coef="0.361824"/>
      <joint joint="joint_6" coef="-0.303598"/>
      <joint joint="joint_7" coef="0.189533"/>
      <joint joint="joint_8" coef="-0.0411209"/>
      <joint joint="joint_9" coef="-0.115375"/>
      <joint joint="joint_10" coef="0.250272"/>
      <joint joint="joint_11" coef="-0.339375"/>
      <joint joint="joint_12" coef="0.366379"/>
      <joint joint="joint_13" coef="-0.325151"/>
      <joint joint="joint_14" coef="0.222839"/>
      <joint joint="joint_15" coef="-0.0792718"/>
      <joint joint="joint_16" coef="-0.140574"/>
    </fixed>
    <fixed name="damp_4" damping="0.0175249" springlength="0">
      <joint joint="joint_1" coef="0.0636355"/>
      <joint joint="joint_2" coef="-0.225828"/>
      <joint joint="joint_3" coef="0.353676"/>
      <joint joint="joint_4" coef="-0.336876"/>
      <joint joint="joint_5" coef="0.18904"/>
      <joint joint="joint_6" coef="0.033139"/>
      <joint joint="joint_7" coef="-0.243153"/>
      <joint joint="joint_8" coef="0.355966"/>
      <joint joint="joint_9" coef="-0.327716"/>
      <joint joint="joint_10" coef="0.169959"/>
      <joint joint="joint_11" coef="0.0560483"/>
      <joint joint="joint_12" coef="-0.259422"/>
      <joint joint="joint_13" coef="0.359386"/>
      <joint joint="joint_14" coef="-0.315329"/>
      <joint joint="joint_15" coef="0.145284"/>
      <joint joint="joint_16" coef="0.165193"/>
    </fixed>
    <fixed name="damp_5" damping="0.0200609" springlength="0">
      <joint joint="joint_1" coef="0.0858493"/>
      <joint joint="joint_2" coef="-0.279473"/>
      <joint joint="joint_3" coef="0.357175"/>
      <joint joint="joint_4" coef="-0.186288"/>
      <joint joint="joint_5" coef="-0.108461"/>
      <joint joint="joint_6" coef="0.328768"/>
      <joint joint="joint_7" coef="-0.328727"/>
      <joint joint="joint_8" coef="0.106879"/>
      <joint joint="joint_9" coef="0.187883"/>
      <joint joint="joint_10" coef="-0.355398"/>
      <joint joint="joint_11" coef="0.282476"/>
      <joint joint="joint_12" coef="-0.0201941"/>
      <joint joint="joint_13" coef="-0.256772"/>
      <joint joint="joint_14" coef="0.359101"/>
      <joint joint="joint_15" coef="-0.218722"/>
      <joint joint="joint_16" coef="-0.168456"/>
    </fixed>
    <fixed name="damp_6" damping="0.0236096" springlength="0">
      <joint joint="joint_1" coef="-0.109082"/>
      <joint joint="joint_2" coef="0.316613"/>
      <joint joint="joint_3" coef="-0.294686"/>
      <joint joint="joint_4" coef="-0.034913"/>
      <joint joint="joint_5" coef="0.329281"/>
      <joint joint="joint_6" coef="-0.290953"/>
      <joint joint="joint_7" coef="-0.0390857"/>
      <joint joint="joint_8" coef="0.328889"/>
      <joint joint="joint_9" coef="-0.288531"/>
      <joint joint="joint_10" coef="-0.0409376"/>
      <joint joint="joint_11" coef="0.329876"/>
      <joint joint="joint_12" coef="-0.288454"/>
      <joint joint="joint_13" coef="-0.0459363"/>
      <joint joint="joint_14" coef="0.332264"/>
      <joint joint="joint_15" coef="-0.287005"/>
      <joint joint="joint_16" coef="-0.158723"/>
    </fixed>
    <fixed name="damp_7" damping="0.0285427" springlength="0">
      <joint joint="joint_1" coef="0.13375"/>
      <joint joint="joint_2" coef="-0.334757"/>
      <joint joint="joint_3" coef="0.178349"/>
      <joint joint="joint_4" coef="0.238858"/>
      <joint joint="joint_5" coef="-0.329153"/>
      <joint joint="joint_6" coef="-0.0343083"/>
      <joint joint="joint_7" coef="0.351617"/>
      <joint joint="joint_8" coef="-0.184554"/>
      <joint joint="joint_9" coef="-0.236766"/>
      <joint joint="joint_10" coef="0.33255"/>
      <joint joint="joint_11" coef="0.0303979"/>
      <joint joint="joint_12" coef="-0.351259"/>
      <joint joint="joint_13" coef="0.18544"/>
      <joint joint="joint_14" coef="0.232067"/>
      <joint joint="joint_15" coef="-0.338807"/>
      <joint joint="joint_16" coef="-0.141369"/>
    </fixed>
    <fixed name="damp_8" damping="0.0355987" springlength="0">
      <joint joint="joint_1" coef="0.16387"/>
      <joint joint="joint_2" coef="-0.338404"/>
      <joint joint="joint_3" coef="0.0286557"/>
      <joint joint="joint_4" coef="0.352285"/>
      <joint joint="joint_5" coef="-0.109689"/>
      <joint joint="joint_6" coef="-0.326877"/>
      <joint joint="joint_7" coef="0.185886"/>
      <joint joint="joint_8" coef="0.284961"/>
      <joint joint="joint_9" coef="-0.250625"/>
      <joint joint="joint_10" coef="-0.227481"/>
      <joint joint="joint_11" coef="0.301378"/>
      <joint joint="joint_12" coef="0.157514"/>
      <joint joint="joint_13" coef="-0.3347"/>
      <joint joint="joint_14" coef="-0.0767836"/>
      <joint joint="joint_15" coef="0.369279"/>
      <joint joint="joint_16" coef="0.120746"/>
    </fixed>
    <fixed name="damp_9" damping="0.0455989" springlength="0">
      <joint joint="joint_1" coef="-0.196495"/>
      <joint joint="joint_2" coef="0.318441"/>
      <joint joint="joint_3" coef="0.126652"/>
      <joint joint="joint_4" coef="-0.322158"/>
      <joint joint="joint_5" coef="-0.18375"/>
      <joint joint="joint_6" coef="0.287321"/>
      <joint joint="joint_7" coef="0.231446"/>
      <joint joint="joint_8" coef="-0.246577"/>
      <joint joint="joint_9" coef="-0.274101"/>
      <joint joint="joint_10" coef="0.199747"/>
      <joint joint="joint_11" coef="0.309808"/>
      <joint joint="joint_12" coef="-0.147674"/>
      <joint joint="joint_13" coef="-0.335451"/>
      <joint joint="joint_14" coef="0.096703"/>
      <joint joint="joint_15" coef="0.380159"/>
      <joint joint="joint_16" coef="0.10127"/>
    </fixed>
    <fixed name="damp_10" damping="0.06044" springlength="0">
      <joint joint="joint_1" coef="0.229323"/>
      <joint joint="joint_2" coef="-0.270689"/>
      <joint joint="joint_3" coef="-0.254147"/>
      <joint joint="joint_4" coef="0.159913"/>
      <joint joint="joint_5" coef="0.35051"/>
      <joint joint="joint_6" coef="0.0409159"/>
      <joint joint="joint_7" coef="-0.327174"/>
      <joint joint="joint_8" coef="-0.224416"/>
      <joint joint="joint_9" coef="0.201848"/>
      <joint joint="joint_10" coef="0.336912"/>
      <joint joint="joint_11" coef="-0.0118928"/>
      <joint joint="joint_12" coef="-0.34271"/>
      <joint joint="joint_13" coef="-0.180476"/>
      <joint joint="joint_14" coef="0.250635"/>
      <joint joint="joint_15" coef="0.358313"/>
      <joint joint="joint_16" coef="0.0801058"/>
    </fixed>
    <fixed name="damp_11" damping="0.084546" springlength="0">
      <joint joint="joint_1" coef="-0.263207"/>
      <joint joint="joint_2" coef="0.196228"/>
      <joint joint="joint_3" coef="0.325193"/>
      <joint joint="joint_4" coef="0.0686961"/>
      <joint joint="joint_5" coef="-0.275021"/>
      <joint joint="joint_6" coef="-0.329943"/>
      <joint joint="joint_7" coef="-0.0314423"/>
      <joint joint="joint_8" coef="0.30032"/>
      <joint joint="joint_9" coef="0.310265"/>
      <joint joint="joint_10" coef="-0.0124823"/>
      <joint joint="joint_11" coef="-0.32133"/>
      <joint joint="joint_12" coef="-0.283078"/>
      <joint joint="joint_13" coef="0.0602087"/>
      <joint joint="joint_14" coef="0.350626"/>
      <joint joint="joint_15" coef="0.310114"/>
      <joint joint="joint_16" coef="0.0593927"/>
    </fixed>
    <fixed name="damp_12" damping="0.126638" springlength="0">
      <joint joint="joint_1" coef="0.301065"/>
      <joint joint="joint_2" coef="-0.101031"/>
      <joint joint="joint_3" coef="-0.321272"/>
      <joint joint="joint_4" coef="-0.262254"/>
      <joint joint="joint_5" coef="0.01013"/>
      <joint joint="joint_6" coef="0.282202"/>
      <joint joint="joint_7" coef="0.347683"/>
      <joint joint="joint_8" coef="0.157986"/>
      <joint joint="joint_9" coef="-0.147715"/>
      <joint joint="joint_10" coef="-0.343529"/>
      <joint joint="joint_11" coef="-0.285139"/>
      <joint joint="joint_12" coef="-0.012259"/>
      <joint joint="joint_13" coef="0.276243"/>
      <joint joint="joint_14" coef="0.376479"/>
      <joint joint="joint_15" coef="0.24606"/>
      <joint joint="joint_16" coef="0.0412072"/>
    </fixed>
    <fixed name="damp_13" damping="0.210014" springlength="0">
      <joint joint="joint_1" coef="-0.342207"/>
      <joint joint="joint_2" coef="-0.0133801"/>
      <joint joint="joint_3" coef="0.235117"/>
      <joint joint="joint_4" coef="0.333513"/>
      <joint joint="joint_5" coef="0.256237"/>
      <joint joint="joint_6" coef="0.0518695"/>
      <joint joint="joint_7" coef="-0.181305"/>
      <joint joint="joint_8" coef="-0.334035"/>
      <joint joint="joint_9" coef="-0.334584"/>
      <joint joint="joint_10" coef="-0.181174"/>
      <joint joint="joint_11" coef="0.0570581"/>
      <joint joint="joint_12" coef="0.274162"/>
      <joint joint="joint_13" coef="0.377046"/>
      <joint joint="joint_14" coef="0.327568"/>
      <joint joint="joint_15" coef="0.173441"/>
      <joint joint="joint_16" coef="0.0258626"/>
    </fixed>
    <fixed name="damp_14" damping="0.412752" springlength="0">
      <joint joint="joint_1" coef="0.386255"/>
      <joint joint="joint_2" coef="0.143919"/>
      <joint joint="joint_3" coef="-0.0736194"/>
      <joint joint="joint_4" coef="-0.237369"/>
      <joint joint="joint_5" coef="-0.321845"/>
      <joint joint="joint_6" coef="-0.316605"/>
      <joint joint="joint_7" coef="-0.227145"/>
      <joint joint="joint_8" coef="-0.0778413"/>
      <joint joint="joint_9" coef="0.0947174"/>
      <joint joint="joint_10" coef="0.2496"/>
      <joint joint="joint_11" coef="0.351433"/>
      <joint joint="joint_12" coef="0.378165"/>
      <joint joint="joint_13" coef="0.32934"/>
      <joint joint="joint_14" coef="0.22378"/>
      <joint joint="joint_15" coef="0.101667"/>
      <joint joint="joint_16" coef="0.0137149"/>
    </fixed>
    <fixed name="damp_15" damping="1.15372" springlength="0">
      <joint joint="joint_1" coef="0.432242"/>
      <joint joint="joint_2" coef="0.282745"/>
      <joint joint="joint_3" coef="0.136776"/>
      <joint joint="joint_4" coef="-0.000223874"/>
      <joint joint="joint_5" coef="-0.122374"/>
      <joint joint="joint_6" coef="-0.22373"/>
      <joint joint="joint_7" coef="-0.298969"/>
      <joint joint="joint_8" coef="-0.344702"/>
      <joint joint="joint_9" coef="-0.359521"/>
      <joint joint="joint_10" coef="-0.344572"/>
      <joint joint="joint_11" coef="-0.303851"/>
      <joint joint="joint_12" coef="-0.243513"/>
      <joint joint="joint_13" coef="-0.172492"/>
      <joint joint="joint_14" coef="-0.10102"/>
      <joint joint="joint_15" coef="-0.0410977"/>
      <joint joint="joint_16" coef="-0.0050978"/>
    </fixed>
    <fixed name="damp_16" damping="6.51199" springlength="0">
      <joint joint="joint_1" coef="0.474847"/>
      <joint joint="joint_2" coef="0.433519"/>
      <joint joint="joint_3" coef="0.392054"/>
      <joint joint="joint_4" coef="0.350712"/>
      <joint joint="joint_5" coef="0.309584"/>
      <joint joint="joint_6" coef="0.269045"/>
      <joint joint="joint_7" coef="0.229421"/>
      <joint joint="joint_8" coef="0.191168"/>
      <joint joint="joint_9" coef="0.154771"/>
      <joint joint="joint_10" coef="0.120763"/>
      <joint joint="joint_11" coef="0.0897292"/>
      <joint joint="joint_12" coef="0.062261"/>
      <joint joint="joint_13" coef="0.038999"/>
      <joint joint="joint_14" coef="0.0205755"/>
      <joint joint="joint_15" coef="0.00765115"/>
      <joint joint="joint_16" coef="0.000877358"/>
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
