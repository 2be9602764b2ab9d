<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="HeadModel" guid="{abc21b2a-48d9-cd08-cd94-69a572195b93}" description="Image-based finite-element human head model with its explicit solver (impact force and blast overpressure in; head kinematics, brain pressures and solver health out)" author="HeadModel contributors" version="0.1.0" license="MIT" generationTool="headmodel-modeldescription 0.1.0" variableNamingConvention="structured" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="HeadModel" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false"/>
  <UnitDefinitions>
    <Unit name="m">
      <BaseUnit m="1"/>
    </Unit>
    <Unit name="s">
      <BaseUnit s="1"/>
    </Unit>
    <Unit name="m/s">
      <BaseUnit m="1" s="-1"/>
    </Unit>
    <Unit name="m/s2">
      <BaseUnit m="1" s="-2"/>
    </Unit>
    <Unit name="N">
      <BaseUnit kg="1" m="1" s="-2"/>
    </Unit>
    <Unit name="Pa">
      <BaseUnit kg="1" m="-1" s="-2"/>
    </Unit>
    <Unit name="1">
      <BaseUnit/>
    </Unit>
    <Unit name="%">
      <BaseUnit factor="0.01"/>
    </Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logEvents" description="Lifecycle: meshing, model set-up, resets, state restores"/>
    <Category name="logStatusWarning" description="Messages with status fmi2Warning"/>
    <Category name="logStatusDiscard" description="Messages with status fmi2Discard (solver failures)"/>
    <Category name="logStatusError" description="Messages with status fmi2Error"/>
    <Category name="logStatusFatal" description="Messages with status fmi2Fatal"/>
    <Category name="logCalls" description="Every fmi2 function call with its arguments"/>
  </LogCategories>
  <DefaultExperiment startTime="0.0" stopTime="0.01" stepSize="0.0001"/>
  <ModelVariables>
    <!-- index 1 -->
    <ScalarVariable name="mesh.elementSize" valueReference="1" description="Element size h: the hexahedron edge (method 1) or the BCC lattice spacing (method 2) the label volume is meshed at" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" min="0.0005" max="0.05" start="0.006"/>
    </ScalarVariable>
    <!-- index 2 -->
    <ScalarVariable name="mesh.method" valueReference="2" description="Meshing route: 1 = voxel hexahedra (hex8, one element per resampled voxel); 2 = conforming multi-material tetrahedra on a body-centred-cubic lattice of spacing h (tet4, average nodal pressure)" causality="parameter" variability="fixed" initial="exact">
      <Integer min="1" max="2" start="1"/>
    </ScalarVariable>
    <!-- index 3 -->
    <ScalarVariable name="mesh.order" valueReference="24" description="Element order: 1 = linear (hex8 or tet4); 2 = the paper&apos;s hybrid (section 2.2): quadratic tetrahedra (tet10) in the brain, spinal cord, CSF, ventricles, venous sinuses and eyes, linear tetrahedra elsewhere (the air sinuses too: a gas has no shear stiffness), joined by mid-side ties; needs mesh.method = 2" causality="parameter" variability="fixed" initial="exact">
      <Integer min="1" max="2" start="1"/>
    </ScalarVariable>
    <!-- index 4 -->
    <ScalarVariable name="mesh.mergeBrain" valueReference="3" description="Merge grey into white matter (cerebrum and cerebellum) before meshing" causality="parameter" variability="fixed" initial="exact">
      <Boolean start="false"/>
    </ScalarVariable>
    <!-- index 5 -->
    <ScalarVariable name="impact.site.x" valueReference="4" description="Impact site x (RAS); the patch is centred on the exterior node nearest the site" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0.0"/>
    </ScalarVariable>
    <!-- index 6 -->
    <ScalarVariable name="impact.site.y" valueReference="5" description="Impact site y (RAS, anterior)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0.066"/>
    </ScalarVariable>
    <!-- index 7 -->
    <ScalarVariable name="impact.site.z" valueReference="6" description="Impact site z (RAS, superior)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0.049"/>
    </ScalarVariable>
    <!-- index 8 -->
    <ScalarVariable name="impact.patchRadius" valueReference="7" description="Radius of the force patch: exterior nodes within it share the force, area-weighted" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" min="0.0001" max="0.2" start="0.015"/>
    </ScalarVariable>
    <!-- index 9 -->
    <ScalarVariable name="blast.direction.x" valueReference="8" description="Blast propagation direction x (normalised inside)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1" start="0.0"/>
    </ScalarVariable>
    <!-- index 10 -->
    <ScalarVariable name="blast.direction.y" valueReference="9" description="Blast propagation direction y (default: front to back)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1" start="-1.0"/>
    </ScalarVariable>
    <!-- index 11 -->
    <ScalarVariable name="blast.direction.z" valueReference="10" description="Blast propagation direction z" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1" start="0.0"/>
    </ScalarVariable>
    <!-- index 12 -->
    <ScalarVariable name="blast.waveSpeed" valueReference="11" description="Front speed c of the planar incident wave" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m/s" min="1.0" max="100000.0" start="727.0"/>
    </ScalarVariable>
    <!-- index 13 -->
    <ScalarVariable name="blast.reflection" valueReference="12" description="Reflection factor R on the facing exterior facets" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1" min="0.0" max="10.0" start="1.0"/>
    </ScalarVariable>
    <!-- index 14 -->
    <ScalarVariable name="solver.massScalingTarget" valueReference="13" description="Target time step of selective mass scaling, variable: elements whose step falls below it as the mesh deforms get mass after each DoStep; 0 = no mass scaling (0.9 x stable step)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="s" min="0.0" max="0.001" start="1e-6"/>
    </ScalarVariable>
    <!-- index 15 -->
    <ScalarVariable name="solver.threads" valueReference="14" description="Threads of this instance&apos;s own pool; 0 = available parallelism (results identical for any count)" causality="parameter" variability="fixed" initial="exact">
      <Integer min="0" max="1024" start="0"/>
    </ScalarVariable>
    <!-- index 16 -->
    <ScalarVariable name="mesh.labelVolume" valueReference="15" description="Path of the user&apos;s NIfTI label volume (ids of the structure table); empty = the default head in resources/" causality="parameter" variability="fixed" initial="exact">
      <String start=""/>
    </ScalarVariable>
    <!-- index 17 -->
    <ScalarVariable name="injury.pressureThreshold" valueReference="16" description="Pressure above which a brain element counts as injured (compression; Zhang et al. 2004)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="Pa" min="1.0" max="1000000000.0" start="173000.0"/>
    </ScalarVariable>
    <!-- index 18 -->
    <ScalarVariable name="injury.strainThreshold" valueReference="17" description="Maximum principal (Green-Lagrange) strain above which a brain element counts as injured (Margulies et al. 1992)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1" min="1e-6" max="10.0" start="0.05"/>
    </ScalarVariable>
    <!-- index 19 -->
    <ScalarVariable name="injury.vonMisesThreshold" valueReference="18" description="Von Mises stress above which a brain element counts as injured (Kang et al. 1997)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="Pa" min="1.0" max="1000000000.0" start="11000.0"/>
    </ScalarVariable>
    <!-- index 20 -->
    <ScalarVariable name="injury.sampleInterval" valueReference="19" description="Solver steps between samples of the injury metrics (at step counts divisible by it)" causality="parameter" variability="fixed" initial="exact">
      <Integer min="1" max="1000000" start="10"/>
    </ScalarVariable>
    <!-- index 21 -->
    <ScalarVariable name="impact.force.x" valueReference="20" description="Impact force x on the patch, held over the communication step" causality="input" variability="continuous" initial="exact">
      <Real unit="N" start="0.0"/>
    </ScalarVariable>
    <!-- index 22 -->
    <ScalarVariable name="impact.force.y" valueReference="21" description="Impact force y on the patch" causality="input" variability="continuous" initial="exact">
      <Real unit="N" start="0.0"/>
    </ScalarVariable>
    <!-- index 23 -->
    <ScalarVariable name="impact.force.z" valueReference="22" description="Impact force z on the patch" causality="input" variability="continuous" initial="exact">
      <Real unit="N" start="0.0"/>
    </ScalarVariable>
    <!-- index 24 -->
    <ScalarVariable name="blast.overpressure" valueReference="23" description="Incident overpressure at the wave&apos;s reference plane (through the most upstream node); a facet at distance d sees p(t - d/c)" causality="input" variability="continuous" initial="exact">
      <Real unit="Pa" start="0.0"/>
    </ScalarVariable>
    <!-- index 25 -->
    <ScalarVariable name="head.acceleration.x" valueReference="30" description="Skull CG acceleration x (mass-weighted, last solver step)" causality="output" variability="continuous">
      <Real unit="m/s2"/>
    </ScalarVariable>
    <!-- index 26 -->
    <ScalarVariable name="head.acceleration.y" valueReference="31" description="Skull CG acceleration y" causality="output" variability="continuous">
      <Real unit="m/s2"/>
    </ScalarVariable>
    <!-- index 27 -->
    <ScalarVariable name="head.acceleration.z" valueReference="32" description="Skull CG acceleration z" causality="output" variability="continuous">
      <Real unit="m/s2"/>
    </ScalarVariable>
    <!-- index 28 -->
    <ScalarVariable name="head.velocity.x" valueReference="33" description="Skull CG velocity x (leapfrog half step before the solver time)" causality="output" variability="continuous">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 29 -->
    <ScalarVariable name="head.velocity.y" valueReference="34" description="Skull CG velocity y" causality="output" variability="continuous">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 30 -->
    <ScalarVariable name="head.velocity.z" valueReference="35" description="Skull CG velocity z" causality="output" variability="continuous">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 31 -->
    <ScalarVariable name="head.position.x" valueReference="36" description="Skull CG position x (RAS)" causality="output" variability="continuous">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- index 32 -->
    <ScalarVariable name="head.position.y" valueReference="37" description="Skull CG position y" causality="output" variability="continuous">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- index 33 -->
    <ScalarVariable name="head.position.z" valueReference="38" description="Skull CG position z" causality="output" variability="continuous">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- index 34 -->
    <ScalarVariable name="impact.position.x" valueReference="39" description="Force-patch position x (weighted average of its nodes)" causality="output" variability="continuous">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- index 35 -->
    <ScalarVariable name="impact.position.y" valueReference="40" description="Force-patch position y" causality="output" variability="continuous">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- index 36 -->
    <ScalarVariable name="impact.position.z" valueReference="41" description="Force-patch position z" causality="output" variability="continuous">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- index 37 -->
    <ScalarVariable name="impact.velocity.x" valueReference="42" description="Force-patch velocity x (weighted average)" causality="output" variability="continuous">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 38 -->
    <ScalarVariable name="impact.velocity.y" valueReference="43" description="Force-patch velocity y" causality="output" variability="continuous">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 39 -->
    <ScalarVariable name="impact.velocity.z" valueReference="44" description="Force-patch velocity z" causality="output" variability="continuous">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 40 -->
    <ScalarVariable name="brain.maxPressure" valueReference="45" description="Maximum pressure -tr(sigma)/3 over the brain elements (last force evaluation)" causality="output" variability="continuous">
      <Real unit="Pa"/>
    </ScalarVariable>
    <!-- index 41 -->
    <ScalarVariable name="brain.minPressure" valueReference="46" description="Minimum pressure over the brain elements (negative: tension)" causality="output" variability="continuous">
      <Real unit="Pa"/>
    </ScalarVariable>
    <!-- index 42 -->
    <ScalarVariable name="solver.timeStep" valueReference="47" description="Solver time step dt" causality="output" variability="continuous">
      <Real unit="s"/>
    </ScalarVariable>
    <!-- index 43 -->
    <ScalarVariable name="solver.addedMass" valueReference="48" description="Mass added by mass scaling, percent of the unscaled mass" causality="output" variability="continuous">
      <Real unit="%"/>
    </ScalarVariable>
    <!-- index 44 -->
    <ScalarVariable name="solver.energyError" valueReference="49" description="Energy balance error |K + W_int - W_ext - K0| / max term" causality="output" variability="continuous">
      <Real unit="%"/>
    </ScalarVariable>
    <!-- index 45 -->
    <ScalarVariable name="solver.steps" valueReference="50" description="Solver steps taken since the start (saturates at 2^31 - 1)" causality="output" variability="discrete">
      <Integer/>
    </ScalarVariable>
    <!-- index 46 -->
    <ScalarVariable name="solver.time" valueReference="51" description="Solver time t0 + n dt: the communication time rounded down to whole solver steps (lags by less than dt)" causality="output" variability="continuous">
      <Real unit="s"/>
    </ScalarVariable>
    <!-- index 47 -->
    <ScalarVariable name="injury.pressureInjuredVolume" valueReference="52" description="Cumulative brain volume whose pressure exceeded injury.pressureThreshold" causality="output" variability="continuous">
      <Real unit="%"/>
    </ScalarVariable>
    <!-- index 48 -->
    <ScalarVariable name="injury.strainInjuredVolume" valueReference="53" description="Cumulative brain volume whose maximum principal strain exceeded injury.strainThreshold" causality="output" variability="continuous">
      <Real unit="%"/>
    </ScalarVariable>
    <!-- index 49 -->
    <ScalarVariable name="injury.vonMisesInjuredVolume" valueReference="54" description="Cumulative brain volume whose von Mises stress exceeded injury.vonMisesThreshold" causality="output" variability="continuous">
      <Real unit="%"/>
    </ScalarVariable>
    <!-- index 50 -->
    <ScalarVariable name="injury.peakMPS" valueReference="55" description="Largest running peak maximum principal strain over the brain elements" causality="output" variability="continuous">
      <Real unit="1"/>
    </ScalarVariable>
    <!-- index 51 -->
    <ScalarVariable name="injury.csdm15" valueReference="56" description="CSDM15: fraction of the brain volume whose running peak MPS is above 0.15" causality="output" variability="continuous">
      <Real unit="1"/>
    </ScalarVariable>
    <!-- index 52 -->
    <ScalarVariable name="sensor.frontal.x" valueReference="60" description="Sensor x (RAS, reference configuration; Nahum et al. 1977 site of the default head)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0.008"/>
    </ScalarVariable>
    <!-- index 53 -->
    <ScalarVariable name="sensor.frontal.y" valueReference="61" description="Sensor y" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0.023"/>
    </ScalarVariable>
    <!-- index 54 -->
    <ScalarVariable name="sensor.frontal.z" valueReference="62" description="Sensor z" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0.053"/>
    </ScalarVariable>
    <!-- index 55 -->
    <ScalarVariable name="sensor.frontal.pressure" valueReference="72" description="Pressure at the sensor: volume-weighted nodal average of the brain element pressures, interpolated at the point (last injury sample)" causality="output" variability="continuous">
      <Real unit="Pa"/>
    </ScalarVariable>
    <!-- index 56 -->
    <ScalarVariable name="sensor.parietal.x" valueReference="63" description="Sensor x (RAS, reference configuration; Nahum et al. 1977 site of the default head)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0.042"/>
    </ScalarVariable>
    <!-- index 57 -->
    <ScalarVariable name="sensor.parietal.y" valueReference="64" description="Sensor y" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="-0.021"/>
    </ScalarVariable>
    <!-- index 58 -->
    <ScalarVariable name="sensor.parietal.z" valueReference="65" description="Sensor z" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0.052000000000000005"/>
    </ScalarVariable>
    <!-- index 59 -->
    <ScalarVariable name="sensor.parietal.pressure" valueReference="73" description="Pressure at the sensor: volume-weighted nodal average of the brain element pressures, interpolated at the point (last injury sample)" causality="output" variability="continuous">
      <Real unit="Pa"/>
    </ScalarVariable>
    <!-- index 60 -->
    <ScalarVariable name="sensor.occipital.x" valueReference="66" description="Sensor x (RAS, reference configuration; Nahum et al. 1977 site of the default head)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0.008"/>
    </ScalarVariable>
    <!-- index 61 -->
    <ScalarVariable name="sensor.occipital.y" valueReference="67" description="Sensor y" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="-0.09"/>
    </ScalarVariable>
    <!-- index 62 -->
    <ScalarVariable name="sensor.occipital.z" valueReference="68" description="Sensor z" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0.009000000000000001"/>
    </ScalarVariable>
    <!-- index 63 -->
    <ScalarVariable name="sensor.occipital.pressure" valueReference="74" description="Pressure at the sensor: volume-weighted nodal average of the brain element pressures, interpolated at the point (last injury sample)" causality="output" variability="continuous">
      <Real unit="Pa"/>
    </ScalarVariable>
    <!-- index 64 -->
    <ScalarVariable name="sensor.posteriorFossa.x" valueReference="69" description="Sensor x (RAS, reference configuration; Nahum et al. 1977 site of the default head)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0.008"/>
    </ScalarVariable>
    <!-- index 65 -->
    <ScalarVariable name="sensor.posteriorFossa.y" valueReference="70" description="Sensor y" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="-0.07"/>
    </ScalarVariable>
    <!-- index 66 -->
    <ScalarVariable name="sensor.posteriorFossa.z" valueReference="71" description="Sensor z" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="-0.041"/>
    </ScalarVariable>
    <!-- index 67 -->
    <ScalarVariable name="sensor.posteriorFossa.pressure" valueReference="75" description="Pressure at the sensor: volume-weighted nodal average of the brain element pressures, interpolated at the point (last injury sample)" causality="output" variability="continuous">
      <Real unit="Pa"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="25"/>
      <Unknown index="26"/>
      <Unknown index="27"/>
      <Unknown index="28"/>
      <Unknown index="29"/>
      <Unknown index="30"/>
      <Unknown index="31"/>
      <Unknown index="32"/>
      <Unknown index="33"/>
      <Unknown index="34"/>
      <Unknown index="35"/>
      <Unknown index="36"/>
      <Unknown index="37"/>
      <Unknown index="38"/>
      <Unknown index="39"/>
      <Unknown index="40"/>
      <Unknown index="41"/>
      <Unknown index="42"/>
      <Unknown index="43"/>
      <Unknown index="44"/>
      <Unknown index="45"/>
      <Unknown index="46"/>
      <Unknown index="47"/>
      <Unknown index="48"/>
      <Unknown index="49"/>
      <Unknown index="50"/>
      <Unknown index="51"/>
      <Unknown index="55"/>
      <Unknown index="59"/>
      <Unknown index="63"/>
      <Unknown index="67"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="25"/>
      <Unknown index="26"/>
      <Unknown index="27"/>
      <Unknown index="28"/>
      <Unknown index="29"/>
      <Unknown index="30"/>
      <Unknown index="31"/>
      <Unknown index="32"/>
      <Unknown index="33"/>
      <Unknown index="34"/>
      <Unknown index="35"/>
      <Unknown index="36"/>
      <Unknown index="37"/>
      <Unknown index="38"/>
      <Unknown index="39"/>
      <Unknown index="40"/>
      <Unknown index="41"/>
      <Unknown index="42"/>
      <Unknown index="43"/>
      <Unknown index="44"/>
      <Unknown index="45"/>
      <Unknown index="46"/>
      <Unknown index="47"/>
      <Unknown index="48"/>
      <Unknown index="49"/>
      <Unknown index="50"/>
      <Unknown index="51"/>
      <Unknown index="55"/>
      <Unknown index="59"/>
      <Unknown index="63"/>
      <Unknown index="67"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
