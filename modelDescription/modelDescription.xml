<?xml version="1.0" encoding="UTF-8"?>
<!--
  The one source of truth of the FMU's interface. Hand-written; build.rs reads
  it and generates the Rust variable table, so names, value references, types,
  causalities, variabilities, start values, the GUID and the log categories
  cannot drift from the binary.

  Value references are grouped by causality (parameters 1.., inputs 100..,
  outputs 200.., calculated parameters 300..) and are unique across all types
  (stricter than FMI 2.0, which only asks for uniqueness per base type), so a
  call with the wrong type for a value reference is always detectable.
  A value reference is never reused for another meaning (docs/interface.md).

  FMI's min and max are inclusive. Where the physics needs a strict bound
  (J1, J2, k > 0, ...) min="0" is the closest statement the schema allows;
  the strict rule is in the description and the value 0 itself is refused by
  the parameter validation at fmi2ExitInitializationMode.
-->
<fmiModelDescription
  fmiVersion="2.0"
  modelName="MovableBridgePowertrain"
  guid="{007e957d-bdea-406d-9792-3b58c71bffe6}"
  description="Drive train of a movable (bascule) bridge reduced to the motor shaft: two inertias joined by a torsional spring-damper, with constant, squirrel-cage, slip-ring or external drive torque, an emergency brake with stick-slip holding, three design load cases and the NEN 6786 / damped-model design rules for comparison."
  version="0.1.0"
  generationTool="hand-written"
  variableNamingConvention="structured"
  numberOfEventIndicators="9">

  <!-- Model Exchange: the importer's solver integrates the four mechanical
       states (twist, phi2, twistRate, w2) and locates the zeros of the nine
       event indicators: brake stops, brake pulse edge, hold exceeded
       (opening, closing), lift-off, landing, slip-ring step up and down (the
       saw-tooth kinks) and the twist rate (the spring torque's extrema, where
       peakSpringTorque is updated). Same binary as Co-Simulation. -->
  <ModelExchange
    modelIdentifier="MovableBridgePowertrain"
    needsExecutionTool="false"
    completedIntegratorStepNotNeeded="false"
    canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="true"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"
    providesDirectionalDerivative="false"/>

  <CoSimulation
    modelIdentifier="MovableBridgePowertrain"
    needsExecutionTool="false"
    canHandleVariableCommunicationStepSize="true"
    canInterpolateInputs="false"
    maxOutputDerivativeOrder="0"
    canRunAsynchronuously="false"
    canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="true"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"
    providesDirectionalDerivative="false"/>

  <UnitDefinitions>
    <Unit name="1">
      <BaseUnit/>
    </Unit>
    <Unit name="rad">
      <BaseUnit rad="1"/>
    </Unit>
    <Unit name="rad/s">
      <BaseUnit s="-1" rad="1"/>
      <DisplayUnit name="rpm" factor="9.549296585513721"/>
    </Unit>
    <Unit name="rad/s2">
      <BaseUnit s="-2" rad="1"/>
    </Unit>
    <Unit name="s">
      <BaseUnit s="1"/>
    </Unit>
    <Unit name="s/rad">
      <BaseUnit s="1" rad="-1"/>
    </Unit>
    <Unit name="N.m">
      <BaseUnit kg="1" m="2" s="-2"/>
    </Unit>
    <Unit name="kg.m2">
      <BaseUnit kg="1" m="2"/>
    </Unit>
    <Unit name="N.m/rad">
      <BaseUnit kg="1" m="2" s="-2" rad="-1"/>
    </Unit>
    <Unit name="N.m.s/rad">
      <BaseUnit kg="1" m="2" s="-1" rad="-1"/>
    </Unit>
  </UnitDefinitions>

  <TypeDefinitions>
    <SimpleType name="LoadCase" description="The scenario that starts at t = startTime">
      <Enumeration>
        <Item name="openingFromClosed" value="1" description="Opening from the closed position: w1 = w0, w2 = 0, the drive switches on"/>
        <Item name="acceleratingAtSpeed" value="2" description="Running at nominal speed wn, then the drive torque steps to its law"/>
        <Item name="brakingAtFullSpeed" value="3" description="Running at nominal speed wn, then emergency stop: drive off, brake on"/>
      </Enumeration>
    </SimpleType>
    <SimpleType name="Direction" description="Direction of motion; mirrors speeds and drive torques, M2 keeps acting in the closing direction">
      <Enumeration>
        <Item name="opening" value="1" description="Positive speeds, bridge opening"/>
        <Item name="closing" value="2" description="Negative speeds, bridge closing"/>
      </Enumeration>
    </SimpleType>
    <SimpleType name="DriveLaw" description="Drive torque law Md(w1)">
      <Enumeration>
        <Item name="constant" value="1" description="Md = M1"/>
        <Item name="squirrelCage" value="2" description="Rational torque-slip curve from motor.Mst, motor.Mbd, motor.sb"/>
        <Item name="slipRing" value="3" description="Saw-tooth just below motor.Mbd up to the breakdown slip, then the natural curve"/>
        <Item name="external" value="4" description="Md = input driveTorque"/>
      </Enumeration>
    </SimpleType>
    <SimpleType name="BrakeLaw" description="Sliding torque law of the emergency brake">
      <Enumeration>
        <Item name="constant" value="1" description="Mb = brake.Mmax while sliding"/>
        <Item name="smoothed" value="2" description="arctan-smoothed pulse between v = 0 and v = wn"/>
      </Enumeration>
    </SimpleType>
  </TypeDefinitions>

  <LogCategories>
    <Category name="logEvents" description="Discrete events of the run: emergency stop, brake held or slipping, deck lift-off and landing, drive-law branch changes; self-sustained cycles recognised; a squirrel-cage motor overloaded (pulls out, overhauled, driven backwards)"/>
    <Category name="logStatusWarning" description="Messages of calls that return fmi2Warning"/>
    <Category name="logStatusDiscard" description="Messages of calls that return fmi2Discard (a communication step computed only up to fmi2LastSuccessfulTime)"/>
    <Category name="logStatusError" description="Messages of calls that return fmi2Error: refused parameters, wrong call sequence, bad arguments"/>
    <Category name="logStatusFatal" description="Messages of calls that return fmi2Fatal: an internal failure; the instance can only be freed"/>
    <Category name="logAll" description="Switches all categories above on or off at once in fmi2SetDebugLogging"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="10" tolerance="1e-06" stepSize="0.01"/>

  <ModelVariables>
    <!-- Parameters (fixed: settable before fmi2ExitInitializationMode only) -->
    <!-- index 1 -->
    <ScalarVariable name="loadCase" valueReference="1" causality="parameter" variability="fixed"
      description="Load case: 1 opening from closed, 2 accelerating/decelerating at speed, 3 braking at full speed">
      <Enumeration declaredType="LoadCase" start="1"/>
    </ScalarVariable>
    <!-- index 2 -->
    <ScalarVariable name="direction" valueReference="2" causality="parameter" variability="fixed"
      description="Direction of motion: 1 opening, 2 closing">
      <Enumeration declaredType="Direction" start="1"/>
    </ScalarVariable>
    <!-- index 3 -->
    <ScalarVariable name="drive" valueReference="3" causality="parameter" variability="fixed"
      description="Drive torque law: 1 constant, 2 squirrelCage, 3 slipRing, 4 external">
      <Enumeration declaredType="DriveLaw" start="1"/>
    </ScalarVariable>
    <!-- index 4 -->
    <ScalarVariable name="J1" valueReference="4" causality="parameter" variability="fixed"
      description="Drive-side inertia (motor rotor, brake disc, couplings); must be &gt; 0">
      <Real unit="kg.m2" min="0" start="0.175"/>
    </ScalarVariable>
    <!-- index 5 -->
    <ScalarVariable name="J2" valueReference="5" causality="parameter" variability="fixed"
      description="Driven-side inertia (deck, counterweight, racks) reduced to the motor shaft; must be &gt; 0">
      <Real unit="kg.m2" min="0" start="0.117"/>
    </ScalarVariable>
    <!-- index 6 -->
    <ScalarVariable name="k" valueReference="6" causality="parameter" variability="fixed"
      description="Equivalent torsional stiffness of the drive line; must be &gt; 0">
      <Real unit="N.m/rad" min="0" start="2.5"/>
    </ScalarVariable>
    <!-- index 7 -->
    <ScalarVariable name="c" valueReference="7" causality="parameter" variability="fixed"
      description="Equivalent damping of the drive line; must be &gt;= 0">
      <Real unit="N.m.s/rad" min="0" start="0.054"/>
    </ScalarVariable>
    <!-- index 8 -->
    <ScalarVariable name="M1" valueReference="8" causality="parameter" variability="fixed"
      description="Constant drive torque (drive = constant; also the drive's maximum torque in the rules for drive = external)">
      <Real unit="N.m" start="19.11"/>
    </ScalarVariable>
    <!-- index 9 -->
    <ScalarVariable name="M2" valueReference="9" causality="parameter" variability="fixed"
      description="Static load torque on J2, acting in the closing direction">
      <Real unit="N.m" start="7.35"/>
    </ScalarVariable>
    <!-- index 10 -->
    <ScalarVariable name="wn" valueReference="10" causality="parameter" variability="fixed"
      description="Nominal speed (load cases 2 and 3; edge of the smoothed brake pulse); must be &gt; 0">
      <Real unit="rad/s" displayUnit="rpm" min="0" start="102.1"/>
    </ScalarVariable>
    <!-- index 11 -->
    <ScalarVariable name="w0" valueReference="11" causality="parameter" variability="fixed"
      description="Starting speed of J1 in load case 1">
      <Real unit="rad/s" displayUnit="rpm" start="0"/>
    </ScalarVariable>
    <!-- index 12 -->
    <ScalarVariable name="preloaded" valueReference="12" causality="parameter" variability="fixed"
      description="Load case 1: true, the shaft carries M2 at t = 0; false, the deck rests on its supports until the shaft torque lifts it">
      <Boolean start="true"/>
    </ScalarVariable>
    <!-- index 13 -->
    <ScalarVariable name="motor.Mst" valueReference="13" causality="parameter" variability="fixed"
      description="Induction motor starting torque Md(s = 1); must be &gt; 0 and &lt; motor.Mbd">
      <Real unit="N.m" min="0" start="11.76"/>
    </ScalarVariable>
    <!-- index 14 -->
    <ScalarVariable name="motor.Mbd" valueReference="14" causality="parameter" variability="fixed"
      description="Induction motor breakdown (maximum) torque; must be &gt; 0 and &gt; motor.Mst">
      <Real unit="N.m" min="0" start="19.11"/>
    </ScalarVariable>
    <!-- index 15 -->
    <ScalarVariable name="motor.sb" valueReference="15" causality="parameter" variability="fixed"
      description="Breakdown slip; must be in (0, 1), and the motor data must give a pole-free torque curve">
      <Real unit="1" min="0" max="1" start="0.4"/>
    </ScalarVariable>
    <!-- index 16 -->
    <ScalarVariable name="motor.sn" valueReference="16" causality="parameter" variability="fixed"
      description="Rated slip at the nominal speed wn; must be in [0, 1)">
      <Real unit="1" min="0" max="1" start="0.03"/>
    </ScalarVariable>
    <!-- index 17 -->
    <ScalarVariable name="motor.b0" valueReference="17" causality="parameter" variability="fixed"
      description="Slip-ring saw-tooth frequency factor; must be &gt; 0">
      <Real unit="1" min="0" start="4.7"/>
    </ScalarVariable>
    <!-- index 18 -->
    <ScalarVariable name="motor.b1" valueReference="18" causality="parameter" variability="fixed"
      description="Slip-ring saw-tooth depth below motor.Mbd; must be &lt;= 0">
      <Real unit="N.m" max="0" start="-3"/>
    </ScalarVariable>
    <!-- index 19 -->
    <ScalarVariable name="brake.law" valueReference="19" causality="parameter" variability="fixed"
      description="Sliding brake torque law: 1 constant, 2 smoothed">
      <Enumeration declaredType="BrakeLaw" start="2"/>
    </ScalarVariable>
    <!-- index 20 -->
    <ScalarVariable name="brake.Mmax" valueReference="20" causality="parameter" variability="fixed"
      description="Maximum (sliding) brake torque; must be &gt;= 0">
      <Real unit="N.m" min="0" start="19.11"/>
    </ScalarVariable>
    <!-- index 21 -->
    <ScalarVariable name="brake.Mhold" valueReference="21" causality="parameter" variability="fixed"
      description="Static holding capacity of the brake; must be &gt;= 0">
      <Real unit="N.m" min="0" start="19.11"/>
    </ScalarVariable>
    <!-- index 22 -->
    <ScalarVariable name="brake.c1" valueReference="22" causality="parameter" variability="fixed"
      description="arctan smoothing factor of the brake pulse at zero speed; must be &gt; 0">
      <Real unit="s/rad" min="0" start="1"/>
    </ScalarVariable>
    <!-- index 23 -->
    <ScalarVariable name="brake.c2" valueReference="23" causality="parameter" variability="fixed"
      description="arctan smoothing factor of the brake pulse at nominal speed; must be &gt; 0">
      <Real unit="s/rad" min="0" start="1"/>
    </ScalarVariable>
    <!-- index 24 -->
    <ScalarVariable name="brake.normalize" valueReference="24" causality="parameter" variability="fixed"
      description="Scale the smoothed brake pulse so that its peak is brake.Mmax">
      <Boolean start="true"/>
    </ScalarVariable>

    <!-- Inputs: hold their value over each communication step -->
    <!-- index 25 -->
    <ScalarVariable name="emergencyStop" valueReference="100" causality="input" variability="discrete"
      description="true: emergency stop (drive off, brake on), latched until the end of the run">
      <Boolean start="false"/>
    </ScalarVariable>
    <!-- index 26 -->
    <ScalarVariable name="driveTorque" valueReference="101" causality="input" variability="continuous"
      description="Drive torque applied as given (sign included) when drive = external">
      <Real unit="N.m" start="0"/>
    </ScalarVariable>
    <!-- index 27 -->
    <ScalarVariable name="loadTorque" valueReference="102" causality="input" variability="continuous"
      description="Extra load torque on J2 in the closing direction (wind, a coupled deck model)">
      <Real unit="N.m" start="0"/>
    </ScalarVariable>

    <!-- Outputs -->
    <!-- index 28 -->
    <ScalarVariable name="phi1" valueReference="200" causality="output" variability="continuous"
      description="Angle of J1 (drive side), positive opening">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- index 29 -->
    <ScalarVariable name="phi2" valueReference="201" causality="output" variability="continuous"
      description="Angle of J2 (driven side) reduced to the motor shaft, positive opening">
      <Real unit="rad" nominal="7.644"/>
    </ScalarVariable>
    <!-- index 30 -->
    <ScalarVariable name="w1" valueReference="202" causality="output" variability="continuous"
      description="Speed of J1 (display unit rpm available)">
      <Real unit="rad/s" displayUnit="rpm"/>
    </ScalarVariable>
    <!-- index 31 -->
    <ScalarVariable name="w2" valueReference="203" causality="output" variability="continuous"
      description="Speed of J2 reduced to the motor shaft (display unit rpm available)">
      <Real unit="rad/s" displayUnit="rpm" nominal="102.1"/>
    </ScalarVariable>
    <!-- index 32 -->
    <ScalarVariable name="springTorque" valueReference="204" causality="output" variability="continuous"
      description="Spring torque k (phi1 - phi2)">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- index 33 -->
    <ScalarVariable name="shaftTorque" valueReference="205" causality="output" variability="continuous"
      description="Shaft torque: spring plus damper torque, positive when the drive pushes the bridge open">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- index 34 -->
    <ScalarVariable name="motorTorque" valueReference="206" causality="output" variability="continuous"
      description="Drive torque Md">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- index 35 -->
    <ScalarVariable name="brakeTorque" valueReference="207" causality="output" variability="continuous"
      description="Brake torque Mb (the holding torque while the brake holds J1)">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- index 36 -->
    <ScalarVariable name="peakSpringTorque" valueReference="208" causality="output" variability="continuous"
      description="max |springTorque| over [startTime, now], located exactly between communication points">
      <Real unit="N.m" min="0"/>
    </ScalarVariable>
    <!-- index 37 -->
    <ScalarVariable name="peakTime" valueReference="209" causality="output" variability="continuous"
      description="Time at which peakSpringTorque occurred">
      <Real unit="s"/>
    </ScalarVariable>
    <!-- index 38 -->
    <ScalarVariable name="brakeHeld" valueReference="210" causality="output" variability="discrete"
      description="J1 is held at rest by the brake">
      <Boolean/>
    </ScalarVariable>
    <!-- index 39 -->
    <ScalarVariable name="onSupports" valueReference="211" causality="output" variability="discrete"
      description="J2 (the deck) rests on its supports">
      <Boolean/>
    </ScalarVariable>

    <!-- Calculated parameters: functions of the parameters only -->
    <!-- index 40 -->
    <ScalarVariable name="epsilon" valueReference="300" causality="calculatedParameter" variability="fixed"
      description="Inertia ratio J2 / (J1 + J2)">
      <Real unit="1" min="0" max="1"/>
    </ScalarVariable>
    <!-- index 41 -->
    <ScalarVariable name="omega" valueReference="301" causality="calculatedParameter" variability="fixed"
      description="Natural frequency of the two-inertia system sqrt(k/J1 + k/J2)">
      <Real unit="rad/s" min="0"/>
    </ScalarVariable>
    <!-- index 42 -->
    <ScalarVariable name="zeta" valueReference="302" causality="calculatedParameter" variability="fixed"
      description="Modal damping ratio of the two-inertia system (c/J1 + c/J2) / (2 omega)">
      <Real unit="1" min="0"/>
    </ScalarVariable>
    <!-- index 43 -->
    <ScalarVariable name="motor.wSync" valueReference="303" causality="calculatedParameter" variability="fixed"
      description="Synchronous speed of the induction motor wn / (1 - motor.sn)">
      <Real unit="rad/s" displayUnit="rpm" min="0"/>
    </ScalarVariable>
    <!-- index 44 -->
    <ScalarVariable name="rule.omega" valueReference="304" causality="calculatedParameter" variability="fixed"
      description="Design-code natural frequency sqrt(k/J2) (rotor clamped, J1 -> infinity)">
      <Real unit="rad/s" min="0"/>
    </ScalarVariable>
    <!-- index 45 -->
    <ScalarVariable name="rule.zeta" valueReference="305" causality="calculatedParameter" variability="fixed"
      description="Design-code damping ratio c / (2 sqrt(k J2))">
      <Real unit="1" min="0"/>
    </ScalarVariable>
    <!-- index 46 -->
    <ScalarVariable name="rule.PhiZeta" valueReference="306" causality="calculatedParameter" variability="fixed"
      description="Dynamic factor of the damped rules 1 + exp(-pi rule.zeta) (paper Eq. 78)">
      <Real unit="1" min="1" max="2"/>
    </ScalarVariable>
    <!-- index 47 -->
    <ScalarVariable name="rule.nen" valueReference="307" causality="calculatedParameter" variability="fixed"
      description="Peak shaft torque of the selected load case by NEN 6786 (paper Table 2)">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- index 48 -->
    <ScalarVariable name="rule.damped" valueReference="308" causality="calculatedParameter" variability="fixed"
      description="Peak shaft torque of the selected load case by the damped model (paper Table 2)">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- The continuous states of Model Exchange (phi2 and w2 are the outputs
         of those names) and their derivatives. The nominal values are those
         of the default parameters; fmi2GetNominalsOfContinuousStates gives
         the actual ones. In Co-Simulation they can be read like outputs. -->
    <!-- index 49 -->
    <ScalarVariable name="twist" valueReference="400" causality="local" variability="continuous" initial="calculated"
      description="Twist of the drive line phi1 - phi2 (springTorque / k); a continuous state">
      <Real unit="rad" nominal="7.644"/>
    </ScalarVariable>
    <!-- index 50 -->
    <ScalarVariable name="twistRate" valueReference="401" causality="local" variability="continuous" initial="calculated"
      description="Twist rate w1 - w2; a continuous state, its zeros are the extrema of springTorque">
      <Real unit="rad/s" nominal="45.64"/>
    </ScalarVariable>
    <!-- index 51 -->
    <ScalarVariable name="der(twist)" valueReference="410" causality="local" variability="continuous" initial="calculated"
      description="Derivative of twist (= twistRate)">
      <Real unit="rad/s" derivative="49"/>
    </ScalarVariable>
    <!-- index 52 -->
    <ScalarVariable name="der(phi2)" valueReference="411" causality="local" variability="continuous" initial="calculated"
      description="Derivative of phi2 (= w2)">
      <Real unit="rad/s" derivative="29"/>
    </ScalarVariable>
    <!-- index 53 -->
    <ScalarVariable name="der(twistRate)" valueReference="412" causality="local" variability="continuous" initial="calculated"
      description="Derivative of twistRate (dw1/dt - dw2/dt)">
      <Real unit="rad/s2" derivative="50"/>
    </ScalarVariable>
    <!-- index 54 -->
    <ScalarVariable name="der(w2)" valueReference="413" causality="local" variability="continuous" initial="calculated"
      description="Derivative of w2 (angular acceleration of J2)">
      <Real unit="rad/s2" derivative="31"/>
    </ScalarVariable>
    <!-- The event indicators of Model Exchange (FMI 3.0 lists them by these
         value references): positive while the current mode holds, exactly 1
         while the switch they watch is not active in the current modes. -->
    <!-- index 55 -->
    <ScalarVariable name="eventIndicator.brakeStops" valueReference="420" causality="local" variability="continuous"
      description="Event indicator 1 of 9: sliding speed of the brake; zero: J1 stops and the brake holds">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- index 56 -->
    <ScalarVariable name="eventIndicator.brakePulseEdge" valueReference="421" causality="local" variability="continuous"
      description="Event indicator 2 of 9: distance of the sliding speed to the smoothed brake pulse's window edge; zero: the clipping starts or ends">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- index 57 -->
    <ScalarVariable name="eventIndicator.holdExceededOpening" valueReference="422" causality="local" variability="continuous"
      description="Event indicator 3 of 9: holding capacity minus the torque on the held J1 (opening); zero: the brake slips">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- index 58 -->
    <ScalarVariable name="eventIndicator.holdExceededClosing" valueReference="423" causality="local" variability="continuous"
      description="Event indicator 4 of 9: holding capacity plus the torque on the held J1 (closing); zero: the brake slips">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- index 59 -->
    <ScalarVariable name="eventIndicator.liftOff" valueReference="424" causality="local" variability="continuous"
      description="Event indicator 5 of 9: load minus shaft torque while the deck rests; zero: the deck lifts off">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- index 60 -->
    <ScalarVariable name="eventIndicator.landing" valueReference="425" causality="local" variability="continuous"
      description="Event indicator 6 of 9: phi2 while the free deck moves down; zero: it lands on its supports">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- index 61 -->
    <ScalarVariable name="eventIndicator.slipRingStepUp" valueReference="426" causality="local" variability="continuous"
      description="Event indicator 7 of 9: per-unit speed to the next saw-tooth kink above; zero: the slip-ring branch steps up">
      <Real unit="1"/>
    </ScalarVariable>
    <!-- index 62 -->
    <ScalarVariable name="eventIndicator.slipRingStepDown" valueReference="427" causality="local" variability="continuous"
      description="Event indicator 8 of 9: per-unit speed above the kink below; zero: the slip-ring branch steps down">
      <Real unit="1"/>
    </ScalarVariable>
    <!-- index 63 -->
    <ScalarVariable name="eventIndicator.twistRate" valueReference="428" causality="local" variability="continuous"
      description="Event indicator 9 of 9: twist rate w1 - w2; zero: an extremum of springTorque (peakSpringTorque is updated)">
      <Real unit="rad/s"/>
    </ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <!-- Outputs and derivatives depend on the states and, in Model Exchange,
         directly on the inputs (driveTorque, loadTorque): no dependencies
         attribute, i.e. on all knowns. -->
    <Outputs>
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
    </Outputs>
    <Derivatives>
      <Unknown index="51"/>
      <Unknown index="52"/>
      <Unknown index="53"/>
      <Unknown index="54"/>
    </Derivatives>
    <!-- The initial outputs come from setting up the load case, which uses
         the parameters and also the inputs at the start time (drive =
         external, an emergency stop already requested): no dependencies
         attribute, i.e. they depend on all knowns. The calculated parameters
         depend exactly on the parameters of their formulas (docs/model.md 1, 3, 5). -->
    <InitialUnknowns>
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
      <Unknown index="40" dependencies="4 5"/>
      <Unknown index="41" dependencies="4 5 6"/>
      <Unknown index="42" dependencies="4 5 6 7"/>
      <Unknown index="43" dependencies="10 16"/>
      <Unknown index="44" dependencies="5 6"/>
      <Unknown index="45" dependencies="5 6 7"/>
      <Unknown index="46" dependencies="5 6 7"/>
      <Unknown index="47" dependencies="1 3 4 5 6 8 9 11 14 20"/>
      <Unknown index="48" dependencies="1 3 4 5 6 7 8 9 11 14 20"/>
      <Unknown index="49"/>
      <Unknown index="50"/>
      <Unknown index="51"/>
      <Unknown index="52"/>
      <Unknown index="53"/>
      <Unknown index="54"/>
    </InitialUnknowns>
  </ModelStructure>

</fmiModelDescription>
