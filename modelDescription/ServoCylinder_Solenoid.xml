<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="ServoCylinder_Solenoid" guid="{f1273ad2-0e29-a5da-c728-e505956d223f}" description="direct-operated single-stage solenoid valve (seed 000: coils, solenoid forces, springs, flow forces) driving a double-acting single-rod cylinder with its load mass" version="0.1.0" generationTool="servo-cylinder-fmu 0.1.0" variableNamingConvention="structured" numberOfEventIndicators="24">
  <ModelExchange modelIdentifier="ServoCylinder" needsExecutionTool="false" completedIntegratorStepNotNeeded="true" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="true"/>
  <CoSimulation modelIdentifier="ServoCylinder" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="true" maxOutputDerivativeOrder="1" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false"/>
  <UnitDefinitions>
    <Unit name="1">
      <BaseUnit/>
    </Unit>
    <Unit name="N">
      <BaseUnit kg="1" m="1" s="-2"/>
    </Unit>
    <Unit name="Pa">
      <BaseUnit kg="1" m="-1" s="-2"/>
      <DisplayUnit name="bar" factor="0.00001"/>
    </Unit>
    <Unit name="m">
      <BaseUnit m="1"/>
      <DisplayUnit name="mm" factor="1000"/>
    </Unit>
    <Unit name="m/s">
      <BaseUnit m="1" s="-1"/>
    </Unit>
    <Unit name="m3/s">
      <BaseUnit m="3" s="-1"/>
      <DisplayUnit name="L/min" factor="60000"/>
    </Unit>
    <Unit name="m2">
      <BaseUnit m="2"/>
    </Unit>
    <Unit name="m3">
      <BaseUnit m="3"/>
    </Unit>
    <Unit name="m3/(s.Pa)">
      <BaseUnit kg="-1" m="4" s="1"/>
    </Unit>
    <Unit name="kg">
      <BaseUnit kg="1"/>
    </Unit>
    <Unit name="N.s/m">
      <BaseUnit kg="1" s="-1"/>
    </Unit>
    <Unit name="kg/m3">
      <BaseUnit kg="1" m="-3"/>
    </Unit>
    <Unit name="m2/s">
      <BaseUnit m="2" s="-1"/>
    </Unit>
    <Unit name="W">
      <BaseUnit kg="1" m="2" s="-3"/>
    </Unit>
    <Unit name="1/s">
      <BaseUnit s="-1"/>
    </Unit>
    <Unit name="s">
      <BaseUnit s="1"/>
    </Unit>
    <Unit name="1/m">
      <BaseUnit m="-1"/>
    </Unit>
    <Unit name="1/(m.s)">
      <BaseUnit m="-1" s="-1"/>
    </Unit>
    <Unit name="s/m">
      <BaseUnit m="-1" s="1"/>
    </Unit>
    <Unit name="rad/s">
      <BaseUnit s="-1" rad="1"/>
    </Unit>
    <Unit name="N/m">
      <BaseUnit kg="1" s="-2"/>
    </Unit>
    <Unit name="m/s2">
      <BaseUnit m="1" s="-2"/>
    </Unit>
    <Unit name="Pa/s">
      <BaseUnit kg="1" m="-1" s="-3"/>
    </Unit>
    <Unit name="m.s">
      <BaseUnit m="1" s="1"/>
    </Unit>
    <Unit name="A">
      <BaseUnit A="1"/>
    </Unit>
    <Unit name="A/s">
      <BaseUnit s="-1" A="1"/>
    </Unit>
    <Unit name="rad">
      <BaseUnit rad="1"/>
    </Unit>
    <Unit name="rad/s2">
      <BaseUnit s="-2" rad="1"/>
    </Unit>
    <Unit name="Wb">
      <BaseUnit kg="1" m="2" s="-2" A="-1"/>
    </Unit>
    <Unit name="V">
      <BaseUnit kg="1" m="2" s="-3" A="-1"/>
    </Unit>
    <Unit name="A.s">
      <BaseUnit s="1" A="1"/>
    </Unit>
    <Unit name="Ohm">
      <BaseUnit kg="1" m="2" s="-3" A="-2"/>
    </Unit>
    <Unit name="H">
      <BaseUnit kg="1" m="2" s="-2" A="-2"/>
    </Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <SimpleType name="1 [-1, 1]">
      <Real unit="1" min="-1" max="1"/>
    </SimpleType>
    <SimpleType name="N">
      <Real unit="N"/>
    </SimpleType>
    <SimpleType name="Pa [0, 1e9]">
      <Real unit="Pa" displayUnit="bar" min="0" max="1000000000"/>
    </SimpleType>
    <SimpleType name="m">
      <Real unit="m" displayUnit="mm"/>
    </SimpleType>
    <SimpleType name="m/s">
      <Real unit="m/s"/>
    </SimpleType>
    <SimpleType name="Pa">
      <Real unit="Pa" displayUnit="bar"/>
    </SimpleType>
    <SimpleType name="m3/s">
      <Real unit="m3/s" displayUnit="L/min"/>
    </SimpleType>
    <SimpleType name="m2 [0, 10]">
      <Real unit="m2" min="0" max="10"/>
    </SimpleType>
    <SimpleType name="m [0, 100]">
      <Real unit="m" displayUnit="mm" min="0" max="100"/>
    </SimpleType>
    <SimpleType name="m3 [0, 100]">
      <Real unit="m3" min="0" max="100"/>
    </SimpleType>
    <SimpleType name="Pa [1e-3, 1e9]">
      <Real unit="Pa" displayUnit="bar" min="0.001" max="1000000000"/>
    </SimpleType>
    <SimpleType name="m3/(s.Pa) [0, 1e-6]">
      <Real unit="m3/(s.Pa)" min="0" max="0.000001"/>
    </SimpleType>
    <SimpleType name="kg [1e-3, 1e9]">
      <Real unit="kg" min="0.001" max="1000000000"/>
    </SimpleType>
    <SimpleType name="N [0, 1e9]">
      <Real unit="N" min="0" max="1000000000"/>
    </SimpleType>
    <SimpleType name="m/s [1e-5, 100]">
      <Real unit="m/s" min="0.00001" max="100"/>
    </SimpleType>
    <SimpleType name="N.s/m [0, 1e9]">
      <Real unit="N.s/m" min="0" max="1000000000"/>
    </SimpleType>
    <SimpleType name="Pa [1e6, 1e12]">
      <Real unit="Pa" displayUnit="bar" min="1000000" max="1000000000000"/>
    </SimpleType>
    <SimpleType name="kg/m3 [100, 2e4]">
      <Real unit="kg/m3" min="100" max="20000"/>
    </SimpleType>
    <SimpleType name="m2/s [1e-8, 1]">
      <Real unit="m2/s" min="0.00000001" max="1"/>
    </SimpleType>
    <SimpleType name="1 [0, 0.5]">
      <Real unit="1" min="0" max="0.5"/>
    </SimpleType>
    <SimpleType name="1">
      <Real unit="1"/>
    </SimpleType>
    <SimpleType name="W">
      <Real unit="W"/>
    </SimpleType>
    <SimpleType name="m3 [0, 1]">
      <Real unit="m3" min="0" max="1"/>
    </SimpleType>
    <SimpleType name="1/s [0, 1e3]">
      <Real unit="1/s" min="0" max="1000"/>
    </SimpleType>
    <SimpleType name="s [0, 100]">
      <Real unit="s" min="0" max="100"/>
    </SimpleType>
    <SimpleType name="m3/(s.Pa) [0, 1e-3]">
      <Real unit="m3/(s.Pa)" min="0" max="0.001"/>
    </SimpleType>
    <SimpleType name="s [0, 10]">
      <Real unit="s" min="0" max="10"/>
    </SimpleType>
    <SimpleType name="1/m">
      <Real unit="1/m"/>
    </SimpleType>
    <SimpleType name="1/(m.s)">
      <Real unit="1/(m.s)"/>
    </SimpleType>
    <SimpleType name="s/m">
      <Real unit="s/m"/>
    </SimpleType>
    <SimpleType name="1 [0, 1]">
      <Real unit="1" min="0" max="1"/>
    </SimpleType>
    <SimpleType name="rad/s [0, 1e5]">
      <Real unit="rad/s" min="0" max="100000"/>
    </SimpleType>
    <SimpleType name="kg [0, 1e9]">
      <Real unit="kg" min="0" max="1000000000"/>
    </SimpleType>
    <SimpleType name="1/s">
      <Real unit="1/s"/>
    </SimpleType>
    <SimpleType name="N/m [0, 1e12]">
      <Real unit="N/m" min="0" max="1000000000000"/>
    </SimpleType>
    <SimpleType name="m ~1e-3">
      <Real unit="m" displayUnit="mm" nominal="0.001"/>
    </SimpleType>
    <SimpleType name="m/s ~0.5">
      <Real unit="m/s" nominal="0.5"/>
    </SimpleType>
    <SimpleType name="m/s2">
      <Real unit="m/s2"/>
    </SimpleType>
    <SimpleType name="1 ~0.021">
      <Real unit="1" nominal="0.021"/>
    </SimpleType>
    <SimpleType name="m ~0.3">
      <Real unit="m" displayUnit="mm" nominal="0.3"/>
    </SimpleType>
    <SimpleType name="m/s ~0.516">
      <Real unit="m/s" nominal="0.516"/>
    </SimpleType>
    <SimpleType name="Pa ~2.1e7">
      <Real unit="Pa" displayUnit="bar" nominal="21000000"/>
    </SimpleType>
    <SimpleType name="Pa/s">
      <Real unit="Pa/s"/>
    </SimpleType>
    <SimpleType name="1 ~1">
      <Real unit="1" nominal="1"/>
    </SimpleType>
    <SimpleType name="m.s ~0.3">
      <Real unit="m.s" nominal="0.3"/>
    </SimpleType>
    <SimpleType name="A ~0.5">
      <Real unit="A" nominal="0.5"/>
    </SimpleType>
    <SimpleType name="A/s">
      <Real unit="A/s"/>
    </SimpleType>
    <SimpleType name="rad ~4e-3">
      <Real unit="rad" nominal="0.004"/>
    </SimpleType>
    <SimpleType name="rad/s">
      <Real unit="rad/s"/>
    </SimpleType>
    <SimpleType name="rad/s ~8.944">
      <Real unit="rad/s" nominal="8.944"/>
    </SimpleType>
    <SimpleType name="rad/s2">
      <Real unit="rad/s2"/>
    </SimpleType>
    <SimpleType name="Pa ~1e5">
      <Real unit="Pa" displayUnit="bar" nominal="100000"/>
    </SimpleType>
    <SimpleType name="m ~5e-4">
      <Real unit="m" displayUnit="mm" nominal="0.0005"/>
    </SimpleType>
    <SimpleType name="m/s ~2.236">
      <Real unit="m/s" nominal="2.236"/>
    </SimpleType>
    <SimpleType name="Wb ~0.1">
      <Real unit="Wb" nominal="0.1"/>
    </SimpleType>
    <SimpleType name="V">
      <Real unit="V"/>
    </SimpleType>
    <SimpleType name="A ~0.1">
      <Real unit="A" nominal="0.1"/>
    </SimpleType>
    <SimpleType name="m ~2e-3">
      <Real unit="m" displayUnit="mm" nominal="0.002"/>
    </SimpleType>
    <SimpleType name="m/s ~0.1">
      <Real unit="m/s" nominal="0.1"/>
    </SimpleType>
    <SimpleType name="m.s ~1e-4">
      <Real unit="m.s" nominal="0.0001"/>
    </SimpleType>
    <SimpleType name="A.s ~1e-3">
      <Real unit="A.s" nominal="0.001"/>
    </SimpleType>
    <SimpleType name="A">
      <Real unit="A"/>
    </SimpleType>
    <SimpleType name="Ohm [0, 1e6]">
      <Real unit="Ohm" min="0" max="1000000"/>
    </SimpleType>
    <SimpleType name="H [0, 1e3]">
      <Real unit="H" min="0" max="1000"/>
    </SimpleType>
    <SimpleType name="1 [0, 1e6]">
      <Real unit="1" min="0" max="1000000"/>
    </SimpleType>
    <SimpleType name="m2 [0, 1]">
      <Real unit="m2" min="0" max="1"/>
    </SimpleType>
    <SimpleType name="m [0, 0.1]">
      <Real unit="m" displayUnit="mm" min="0" max="0.1"/>
    </SimpleType>
    <SimpleType name="V [0, 1e4]">
      <Real unit="V" min="0" max="10000"/>
    </SimpleType>
    <SimpleType name="kg [0, 100]">
      <Real unit="kg" min="0" max="100"/>
    </SimpleType>
    <SimpleType name="N/m [0, 1e9]">
      <Real unit="N/m" min="0" max="1000000000"/>
    </SimpleType>
    <SimpleType name="m [0, 10]">
      <Real unit="m" displayUnit="mm" min="0" max="10"/>
    </SimpleType>
    <SimpleType name="SupplyModel" description="ideal_source, fixed_pump, compensated_pump">
      <Integer min="1" max="3"/>
    </SimpleType>
    <SimpleType name="ControlMode" description="open_loop, pid_feedforward, pi_spool">
      <Integer min="1" max="3"/>
    </SimpleType>
    <SimpleType name="LoadCausality" description="force_input, motion_input">
      <Integer min="1" max="2"/>
    </SimpleType>
  </TypeDefinitions>
  <LogCategories>
    <Category name="logEvents" description="mode switches: stick-slip, end stops, spool limits"/>
    <Category name="logStatusWarning" description="calls that returned fmi2Warning"/>
    <Category name="logStatusDiscard" description="steps that returned fmi2Discard"/>
    <Category name="logStatusError" description="calls that returned fmi2Error: bad arguments, illegal call order"/>
    <Category name="logStatusFatal" description="calls that returned fmi2Fatal"/>
    <Category name="logAll" description="every message, including informational ones"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="2" tolerance="0.000001" stepSize="0.001"/>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" description="valve command; +1 fully opens P-&gt;A and B-&gt;T (extending), -1 fully opens P-&gt;B and A-&gt;T" causality="input" variability="continuous">
      <Real declaredType="1 [-1, 1]" start="0.5"/>
    </ScalarVariable>
    <ScalarVariable name="F_ext" valueReference="1" description="external force on the rod; positive pushes the rod in (opposes extension), F_L of seed 000 eq. 2.1d" causality="input" variability="continuous">
      <Real declaredType="N" start="1000"/>
    </ScalarVariable>
    <ScalarVariable name="p_S" valueReference="2" description="supply pressure at port P (absolute)" causality="input" variability="continuous">
      <Real declaredType="Pa [0, 1e9]" start="21000000"/>
    </ScalarVariable>
    <ScalarVariable name="p_T" valueReference="3" description="tank pressure at port T (absolute)" causality="input" variability="continuous">
      <Real declaredType="Pa [0, 1e9]" start="100000"/>
    </ScalarVariable>
    <ScalarVariable name="y" valueReference="4" description="piston position; 0 = fully retracted, cylinder.stroke = fully extended" causality="output" variability="continuous" initial="calculated">
      <Real declaredType="m"/>
    </ScalarVariable>
    <ScalarVariable name="v" valueReference="5" description="piston velocity, positive extending" causality="output" variability="continuous" initial="calculated">
      <Real declaredType="m/s"/>
    </ScalarVariable>
    <ScalarVariable name="p_A" valueReference="6" description="pressure in chamber A (cap end), absolute" causality="output" variability="continuous" initial="calculated">
      <Real declaredType="Pa"/>
    </ScalarVariable>
    <ScalarVariable name="p_B" valueReference="7" description="pressure in chamber B (rod end), absolute" causality="output" variability="continuous" initial="calculated">
      <Real declaredType="Pa"/>
    </ScalarVariable>
    <ScalarVariable name="q_A" valueReference="8" description="valve flow into chamber A" causality="output" variability="continuous" initial="calculated">
      <Real declaredType="m3/s"/>
    </ScalarVariable>
    <ScalarVariable name="q_B" valueReference="9" description="valve flow into chamber B" causality="output" variability="continuous" initial="calculated">
      <Real declaredType="m3/s"/>
    </ScalarVariable>
    <ScalarVariable name="x_v" valueReference="10" description="spool position; positive opens P-&gt;A and B-&gt;T" causality="output" variability="continuous" initial="calculated">
      <Real declaredType="m"/>
    </ScalarVariable>
    <ScalarVariable name="F_f" valueReference="11" description="friction force on the piston, opposing motion (while stuck: the static friction that holds the load)" causality="output" variability="continuous" initial="calculated">
      <Real declaredType="N"/>
    </ScalarVariable>
    <ScalarVariable name="cylinder.A_A" valueReference="24" description="piston area on the cap side (chamber A)" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="m2 [0, 10]" start="0.003117"/>
    </ScalarVariable>
    <ScalarVariable name="cylinder.A_B" valueReference="25" description="annulus area on the rod side (chamber B)" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="m2 [0, 10]" start="0.002099"/>
    </ScalarVariable>
    <ScalarVariable name="cylinder.stroke" valueReference="26" description="piston stroke between the end stops" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="m [0, 100]" start="0.3"/>
    </ScalarVariable>
    <ScalarVariable name="cylinder.V_A0" valueReference="27" description="volume of chamber A at y = 0, hoses included (its smallest)" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="m3 [0, 100]" start="0.0002"/>
    </ScalarVariable>
    <ScalarVariable name="cylinder.V_B0" valueReference="28" description="volume of chamber B at y = stroke, hoses included (its smallest)" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="m3 [0, 100]" start="0.0002"/>
    </ScalarVariable>
    <ScalarVariable name="cylinder.y_start" valueReference="29" description="initial piston position (0 ... stroke)" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="m [0, 100]" start="0.1"/>
    </ScalarVariable>
    <ScalarVariable name="cylinder.p_A_start" valueReference="30" description="initial pressure in chamber A (absolute)" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="Pa [1e-3, 1e9]" start="100000"/>
    </ScalarVariable>
    <ScalarVariable name="cylinder.p_B_start" valueReference="31" description="initial pressure in chamber B (absolute)" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="Pa [1e-3, 1e9]" start="100000"/>
    </ScalarVariable>
    <ScalarVariable name="cylinder.C_leak" valueReference="32" description="laminar internal leakage coefficient A -&gt; B across the piston" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="m3/(s.Pa) [0, 1e-6]" start="0.0000000000002"/>
    </ScalarVariable>
    <ScalarVariable name="load.m" valueReference="33" description="total moving mass: piston, rod and load (below 1 g the model leaves its validity)" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="kg [1e-3, 1e9]" start="100"/>
    </ScalarVariable>
    <ScalarVariable name="friction.F_s" valueReference="34" description="static (breakaway) friction F0 of seed 000 eq. 2.1e; the piston sticks while the net force stays within it" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="N [0, 1e9]" start="400"/>
    </ScalarVariable>
    <ScalarVariable name="friction.F_c" valueReference="35" description="Coulomb friction (at most friction.F_s)" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="N [0, 1e9]" start="250"/>
    </ScalarVariable>
    <ScalarVariable name="friction.v_s" valueReference="36" description="Stribeck velocity (at least 10 um/s: below that the Stribeck curve is a step, resolved only at enormous cost)" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="m/s [1e-5, 100]" start="0.02"/>
    </ScalarVariable>
    <ScalarVariable name="friction.b" valueReference="37" description="viscous friction coefficient" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="N.s/m [0, 1e9]" start="2000"/>
    </ScalarVariable>
    <ScalarVariable name="fluid.beta" valueReference="38" description="bulk modulus of the air-free liquid (1 MPa ... 1 TPa)" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="Pa [1e6, 1e12]" start="1000000000"/>
    </ScalarVariable>
    <ScalarVariable name="fluid.rho" valueReference="39" description="density (100 ... 20000 kg/m3: the range of liquids)" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="kg/m3 [100, 2e4]" start="870"/>
    </ScalarVariable>
    <ScalarVariable name="fluid.nu" valueReference="40" description="kinematic viscosity (sets the laminar-turbulent transition of the edges)" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="m2/s [1e-8, 1]" start="0.000046"/>
    </ScalarVariable>
    <ScalarVariable name="fluid.air_fraction" valueReference="41" description="free-air volume fraction at 1e5 Pa; sets the cavitation floor (pressures fall towards 0 Pa, never below)" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="1 [0, 0.5]" start="0.00001"/>
    </ScalarVariable>
    <ScalarVariable name="y_ref" valueReference="42" description="position demand of the controller (control.mode pid_feedforward or pi_spool); ignored in open_loop" causality="input" variability="continuous">
      <Real declaredType="m" start="0.1"/>
    </ScalarVariable>
    <ScalarVariable name="u_valve" valueReference="43" description="valve command actually applied: u in open_loop, the controller output otherwise" causality="output" variability="continuous" initial="calculated">
      <Real declaredType="1"/>
    </ScalarVariable>
    <ScalarVariable name="y_d" valueReference="44" description="filtered position demand of the pid_feedforward controller (y_ref itself in pi_spool; y in open_loop)" causality="output" variability="continuous" initial="calculated">
      <Real declaredType="m"/>
    </ScalarVariable>
    <ScalarVariable name="p_supply" valueReference="45" description="pressure at port P: the input p_S for ideal_source, the supply-volume pressure for the pumps" causality="output" variability="continuous" initial="calculated">
      <Real declaredType="Pa"/>
    </ScalarVariable>
    <ScalarVariable name="q_pump" valueReference="46" description="flow delivered by the supply: pump flow, or the flow drawn from the ideal source" causality="output" variability="continuous" initial="calculated">
      <Real declaredType="m3/s"/>
    </ScalarVariable>
    <ScalarVariable name="q_relief" valueReference="47" description="flow through the relief valve to tank" causality="output" variability="continuous" initial="calculated">
      <Real declaredType="m3/s"/>
    </ScalarVariable>
    <ScalarVariable name="P_hyd" valueReference="48" description="hydraulic power drawn from the supply: (p_supply - p_T) q_pump" causality="output" variability="continuous" initial="calculated">
      <Real declaredType="W"/>
    </ScalarVariable>
    <ScalarVariable name="supply.V" valueReference="49" description="volume between pump, relief valve and port P (pump supply models)" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="m3 [0, 100]" start="0.001"/>
    </ScalarVariable>
    <ScalarVariable name="supply.p_start" valueReference="50" description="initial supply pressure (pump supply models)" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="Pa [1e-3, 1e9]" start="100000"/>
    </ScalarVariable>
    <ScalarVariable name="pump.D" valueReference="51" description="displacement per revolution at full stroke" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="m3 [0, 1]" start="0.00005"/>
    </ScalarVariable>
    <ScalarVariable name="pump.n" valueReference="52" description="shaft speed in revolutions per second" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="1/s [0, 1e3]" start="25"/>
    </ScalarVariable>
    <ScalarVariable name="pump.C_leak" valueReference="53" description="volumetric loss coefficient: delivered flow = D n stroke - C_leak (p_supply - p_T)" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="m3/(s.Pa) [0, 1e-6]" start="0.000000000001"/>
    </ScalarVariable>
    <ScalarVariable name="pump.p_cut_in" valueReference="54" description="compensated_pump: pressure up to which the pump runs at full displacement" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="Pa [0, 1e9]" start="20000000"/>
    </ScalarVariable>
    <ScalarVariable name="pump.p_cut_off" valueReference="55" description="compensated_pump: pressure at which the displacement reaches zero (above pump.p_cut_in)" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="Pa [0, 1e9]" start="21000000"/>
    </ScalarVariable>
    <ScalarVariable name="pump.tau" valueReference="56" description="compensated_pump: time constant of the stroking dynamics" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="s [0, 100]" start="0.02"/>
    </ScalarVariable>
    <ScalarVariable name="relief.p_crack" valueReference="57" description="cracking pressure of the relief valve (pump supply models)" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="Pa [0, 1e9]" start="22000000"/>
    </ScalarVariable>
    <ScalarVariable name="relief.k" valueReference="58" description="pressure-flow gradient of the relief valve above cracking" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="m3/(s.Pa) [0, 1e-3]" start="0.00000000125"/>
    </ScalarVariable>
    <ScalarVariable name="relief.tau" valueReference="59" description="opening time constant of the relief valve" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="s [0, 10]" start="0.001"/>
    </ScalarVariable>
    <ScalarVariable name="control.kp" valueReference="60" description="pid_feedforward: proportional gain, valve command per metre of error" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="1/m" start="20"/>
    </ScalarVariable>
    <ScalarVariable name="control.ki" valueReference="61" description="pid_feedforward: integral gain" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="1/(m.s)" start="0"/>
    </ScalarVariable>
    <ScalarVariable name="control.kd" valueReference="62" description="pid_feedforward: derivative gain, on the error rate v_d - v" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="s/m" start="0"/>
    </ScalarVariable>
    <ScalarVariable name="control.ff_gain" valueReference="63" description="pid_feedforward: weight of the feedforward (1 = eq. 2.21, 0 = feedback only)" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="1 [0, 1]" start="1"/>
    </ScalarVariable>
    <ScalarVariable name="control.omega_ref" valueReference="64" description="pid_feedforward: natural frequency of the critically damped demand filter giving y_d, v_d, a_d" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="rad/s [0, 1e5]" start="20"/>
    </ScalarVariable>
    <ScalarVariable name="control.ff_m" valueReference="65" description="pid_feedforward: the feedforward&apos;s model of the moving mass" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="kg [0, 1e9]" start="100"/>
    </ScalarVariable>
    <ScalarVariable name="control.ff_b" valueReference="66" description="pid_feedforward: the feedforward&apos;s model of the viscous friction" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="N.s/m [0, 1e9]" start="2000"/>
    </ScalarVariable>
    <ScalarVariable name="control.ff_F0" valueReference="67" description="pid_feedforward: the feedforward&apos;s friction level F0 (seed 000 eq. 2.17)" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="N [0, 1e9]" start="400"/>
    </ScalarVariable>
    <ScalarVariable name="control.kp_spool" valueReference="68" description="pi_spool: proportional gain, spool metres per metre of error" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="1" start="0.02"/>
    </ScalarVariable>
    <ScalarVariable name="control.ki_spool" valueReference="69" description="pi_spool: integral gain, spool metres per metre-second of error" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="1/s" start="0"/>
    </ScalarVariable>
    <ScalarVariable name="q_P" valueReference="70" description="valve flow drawn from port P (through P-&gt;A and P-&gt;B)" causality="output" variability="continuous" initial="calculated">
      <Real declaredType="m3/s"/>
    </ScalarVariable>
    <ScalarVariable name="load.k" valueReference="71" description="spring from the rod to ground, relaxed at y = 0 (seed 000&apos;s k_s y load); adds to F_ext" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="N/m [0, 1e12]" start="0"/>
    </ScalarVariable>
    <ScalarVariable name="y_in" valueReference="72" description="motion_input: rod position imposed by the external model (clamped to 0 ... cylinder.stroke)" causality="input" variability="continuous">
      <Real declaredType="m" start="0.1"/>
    </ScalarVariable>
    <ScalarVariable name="v_in" valueReference="73" description="motion_input: rod velocity imposed by the external model; also the rate of y_in within a step unless its own derivative is given" causality="input" variability="continuous">
      <Real declaredType="m/s" start="0"/>
    </ScalarVariable>
    <ScalarVariable name="F_rod" valueReference="74" description="force the cylinder exerts on the load, positive pushing the rod out: p_A A_A - p_B A_B - F_f" causality="output" variability="continuous" initial="calculated">
      <Real declaredType="N"/>
    </ScalarVariable>
    <ScalarVariable name="spool.x" valueReference="75" description="spool position (= the output x_v)" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="m ~1e-3" reinit="true"/>
    </ScalarVariable>
    <ScalarVariable name="der(spool.x)" valueReference="76" description="time derivative of spool.x" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="m/s" derivative="64"/>
    </ScalarVariable>
    <ScalarVariable name="spool.v" valueReference="77" description="spool velocity" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="m/s ~0.5" reinit="true"/>
    </ScalarVariable>
    <ScalarVariable name="der(spool.v)" valueReference="78" description="time derivative of spool.v" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="m/s2" derivative="66"/>
    </ScalarVariable>
    <ScalarVariable name="chamber_A.s" valueReference="79" description="log specific volume ln(theta(p_A)) of the oil-air mixture in chamber A (a state better conditioned than p_A near the cavitation floor)" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="1 ~0.021" reinit="true"/>
    </ScalarVariable>
    <ScalarVariable name="der(chamber_A.s)" valueReference="80" description="time derivative of chamber_A.s" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="1/s" derivative="68"/>
    </ScalarVariable>
    <ScalarVariable name="chamber_B.s" valueReference="81" description="log specific volume ln(theta(p_B)) of the oil-air mixture in chamber B" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="1 ~0.021" reinit="true"/>
    </ScalarVariable>
    <ScalarVariable name="der(chamber_B.s)" valueReference="82" description="time derivative of chamber_B.s" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="1/s" derivative="70"/>
    </ScalarVariable>
    <ScalarVariable name="piston.y" valueReference="83" description="piston position (= the output y; held at the imposed motion in motion_input causality)" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="m ~0.3" reinit="true"/>
    </ScalarVariable>
    <ScalarVariable name="der(piston.y)" valueReference="84" description="time derivative of piston.y" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="m/s" derivative="72"/>
    </ScalarVariable>
    <ScalarVariable name="piston.v" valueReference="85" description="piston velocity (= the output v)" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="m/s ~0.516" reinit="true"/>
    </ScalarVariable>
    <ScalarVariable name="der(piston.v)" valueReference="86" description="time derivative of piston.v" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="m/s2" derivative="74"/>
    </ScalarVariable>
    <ScalarVariable name="supply.s" valueReference="87" description="log specific volume of the supply volume (pump supply models; constant with ideal_source)" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="1 ~0.021" reinit="true"/>
    </ScalarVariable>
    <ScalarVariable name="der(supply.s)" valueReference="88" description="time derivative of supply.s" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="1/s" derivative="76"/>
    </ScalarVariable>
    <ScalarVariable name="relief.x" valueReference="89" description="relief-valve opening: the overpressure the poppet has followed (pump supply models)" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="Pa ~2.1e7" reinit="true"/>
    </ScalarVariable>
    <ScalarVariable name="der(relief.x)" valueReference="90" description="time derivative of relief.x" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="Pa/s" derivative="78"/>
    </ScalarVariable>
    <ScalarVariable name="pump.stroke" valueReference="91" description="stroke fraction of the compensated pump (compensated_pump only)" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="1 ~1" reinit="true"/>
    </ScalarVariable>
    <ScalarVariable name="der(pump.stroke)" valueReference="92" description="time derivative of pump.stroke" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="1/s" derivative="80"/>
    </ScalarVariable>
    <ScalarVariable name="control.e_int" valueReference="93" description="integral of the position error (closed-loop control modes)" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="m.s ~0.3" reinit="true"/>
    </ScalarVariable>
    <ScalarVariable name="der(control.e_int)" valueReference="94" description="time derivative of control.e_int" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="m" derivative="82"/>
    </ScalarVariable>
    <ScalarVariable name="control.y_d" valueReference="95" description="filtered position demand (pid_feedforward)" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="m ~0.3" reinit="true"/>
    </ScalarVariable>
    <ScalarVariable name="der(control.y_d)" valueReference="96" description="time derivative of control.y_d" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="m/s" derivative="84"/>
    </ScalarVariable>
    <ScalarVariable name="control.v_d" valueReference="97" description="rate of the filtered position demand (pid_feedforward)" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="m/s ~0.516" reinit="true"/>
    </ScalarVariable>
    <ScalarVariable name="der(control.v_d)" valueReference="98" description="time derivative of control.v_d" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="m/s2" derivative="86"/>
    </ScalarVariable>
    <ScalarVariable name="solenoid.i_1" valueReference="99" description="current of coil 1, pulling +x (solenoid)" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="A ~0.5" reinit="true"/>
    </ScalarVariable>
    <ScalarVariable name="der(solenoid.i_1)" valueReference="100" description="time derivative of solenoid.i_1" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="A/s" derivative="88"/>
    </ScalarVariable>
    <ScalarVariable name="solenoid.i_2" valueReference="101" description="current of coil 2, pulling -x (solenoid)" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="A ~0.5" reinit="true"/>
    </ScalarVariable>
    <ScalarVariable name="der(solenoid.i_2)" valueReference="102" description="time derivative of solenoid.i_2" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="A/s" derivative="90"/>
    </ScalarVariable>
    <ScalarVariable name="ehsv.theta" valueReference="103" description="armature-flapper angle (ehsv)" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="rad ~4e-3" reinit="true"/>
    </ScalarVariable>
    <ScalarVariable name="der(ehsv.theta)" valueReference="104" description="time derivative of ehsv.theta" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="rad/s" derivative="92"/>
    </ScalarVariable>
    <ScalarVariable name="ehsv.omega" valueReference="105" description="armature-flapper angular velocity (ehsv)" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="rad/s ~8.944" reinit="true"/>
    </ScalarVariable>
    <ScalarVariable name="der(ehsv.omega)" valueReference="106" description="time derivative of ehsv.omega" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="rad/s2" derivative="94"/>
    </ScalarVariable>
    <ScalarVariable name="ehsv.p_a" valueReference="107" description="pressure of pilot chamber a, driving both spools to +x (ehsv)" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="Pa ~1e5" reinit="true"/>
    </ScalarVariable>
    <ScalarVariable name="der(ehsv.p_a)" valueReference="108" description="time derivative of ehsv.p_a" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="Pa/s" derivative="96"/>
    </ScalarVariable>
    <ScalarVariable name="ehsv.p_b" valueReference="109" description="pressure of pilot chamber b (ehsv)" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="Pa ~1e5" reinit="true"/>
    </ScalarVariable>
    <ScalarVariable name="der(ehsv.p_b)" valueReference="110" description="time derivative of ehsv.p_b" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="Pa/s" derivative="98"/>
    </ScalarVariable>
    <ScalarVariable name="ehsv.x_B" valueReference="111" description="position of spool B, metering B-&gt;T for x &gt; 0 (ehsv; spool A is spool.x)" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="m ~5e-4" reinit="true"/>
    </ScalarVariable>
    <ScalarVariable name="der(ehsv.x_B)" valueReference="112" description="time derivative of ehsv.x_B" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="m/s" derivative="100"/>
    </ScalarVariable>
    <ScalarVariable name="ehsv.v_B" valueReference="113" description="velocity of spool B (ehsv)" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="m/s ~2.236" reinit="true"/>
    </ScalarVariable>
    <ScalarVariable name="der(ehsv.v_B)" valueReference="114" description="time derivative of ehsv.v_B" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="m/s2" derivative="102"/>
    </ScalarVariable>
    <ScalarVariable name="pilot.lambda_a" valueReference="115" description="flux linkage of solenoid a, pushing the pilot to +x (pilot_operated)" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="Wb ~0.1" reinit="true"/>
    </ScalarVariable>
    <ScalarVariable name="der(pilot.lambda_a)" valueReference="116" description="time derivative of pilot.lambda_a" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="V" derivative="104"/>
    </ScalarVariable>
    <ScalarVariable name="pilot.i_da" valueReference="117" description="eddy current of solenoid a (pilot_operated)" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="A ~0.1" reinit="true"/>
    </ScalarVariable>
    <ScalarVariable name="der(pilot.i_da)" valueReference="118" description="time derivative of pilot.i_da" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="A/s" derivative="106"/>
    </ScalarVariable>
    <ScalarVariable name="pilot.lambda_b" valueReference="119" description="flux linkage of solenoid b (pilot_operated)" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="Wb ~0.1" reinit="true"/>
    </ScalarVariable>
    <ScalarVariable name="der(pilot.lambda_b)" valueReference="120" description="time derivative of pilot.lambda_b" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="V" derivative="108"/>
    </ScalarVariable>
    <ScalarVariable name="pilot.i_db" valueReference="121" description="eddy current of solenoid b (pilot_operated)" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="A ~0.1" reinit="true"/>
    </ScalarVariable>
    <ScalarVariable name="der(pilot.i_db)" valueReference="122" description="time derivative of pilot.i_db" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="A/s" derivative="110"/>
    </ScalarVariable>
    <ScalarVariable name="pilot.x_p" valueReference="123" description="pilot spool position (pilot_operated; the main spool is spool.x)" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="m ~2e-3" reinit="true"/>
    </ScalarVariable>
    <ScalarVariable name="der(pilot.x_p)" valueReference="124" description="time derivative of pilot.x_p" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="m/s" derivative="112"/>
    </ScalarVariable>
    <ScalarVariable name="pilot.v_p" valueReference="125" description="pilot spool velocity (pilot_operated)" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="m/s ~0.1" reinit="true"/>
    </ScalarVariable>
    <ScalarVariable name="der(pilot.v_p)" valueReference="126" description="time derivative of pilot.v_p" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="m/s2" derivative="114"/>
    </ScalarVariable>
    <ScalarVariable name="pilot.p_a" valueReference="127" description="pressure of control chamber a, pushing the main spool to +x (pilot_operated)" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="Pa ~1e5" reinit="true"/>
    </ScalarVariable>
    <ScalarVariable name="der(pilot.p_a)" valueReference="128" description="time derivative of pilot.p_a" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="Pa/s" derivative="116"/>
    </ScalarVariable>
    <ScalarVariable name="pilot.p_b" valueReference="129" description="pressure of control chamber b (pilot_operated)" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="Pa ~1e5" reinit="true"/>
    </ScalarVariable>
    <ScalarVariable name="der(pilot.p_b)" valueReference="130" description="time derivative of pilot.p_b" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="Pa/s" derivative="118"/>
    </ScalarVariable>
    <ScalarVariable name="pilot.e_x" valueReference="131" description="integral of the main-spool position error of the valve&apos;s PID (pilot_operated)" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="m.s ~1e-4" reinit="true"/>
    </ScalarVariable>
    <ScalarVariable name="der(pilot.e_x)" valueReference="132" description="time derivative of pilot.e_x" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="m" derivative="120"/>
    </ScalarVariable>
    <ScalarVariable name="pilot.e_ia" valueReference="133" description="integral of the current error of solenoid a&apos;s PI (pilot_operated)" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="A.s ~1e-3" reinit="true"/>
    </ScalarVariable>
    <ScalarVariable name="der(pilot.e_ia)" valueReference="134" description="time derivative of pilot.e_ia" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="A" derivative="122"/>
    </ScalarVariable>
    <ScalarVariable name="pilot.e_ib" valueReference="135" description="integral of the current error of solenoid b&apos;s PI (pilot_operated)" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="A.s ~1e-3" reinit="true"/>
    </ScalarVariable>
    <ScalarVariable name="der(pilot.e_ib)" valueReference="136" description="time derivative of pilot.e_ib" causality="local" variability="continuous" initial="calculated">
      <Real declaredType="A" derivative="124"/>
    </ScalarVariable>
    <ScalarVariable name="i_coil_a" valueReference="137" description="coil current: coil 1 (solenoid), the torque-motor current (ehsv), solenoid a (pilot_operated); 0 for ideal_servo and proportional (no coil modelled)" causality="output" variability="continuous" initial="calculated">
      <Real declaredType="A"/>
    </ScalarVariable>
    <ScalarVariable name="i_coil_b" valueReference="138" description="coil current: coil 2 (solenoid), solenoid b (pilot_operated); 0 otherwise" causality="output" variability="continuous" initial="calculated">
      <Real declaredType="A"/>
    </ScalarVariable>
    <ScalarVariable name="valve.solenoid.R" valueReference="148" description="solenoid: coil resistance (each coil)" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="Ohm [0, 1e6]" start="24"/>
    </ScalarVariable>
    <ScalarVariable name="valve.solenoid.L" valueReference="149" description="solenoid: coil inductance, constant (seed 000 eq. 2.13a)" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="H [0, 1e3]" start="0.14"/>
    </ScalarVariable>
    <ScalarVariable name="valve.solenoid.N" valueReference="150" description="solenoid: coil turns" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="1 [0, 1e6]" start="1500"/>
    </ScalarVariable>
    <ScalarVariable name="valve.solenoid.A" valueReference="151" description="solenoid: air-gap (pole) area" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="m2 [0, 1]" start="0.00015"/>
    </ScalarVariable>
    <ScalarVariable name="valve.solenoid.g0" valueReference="152" description="solenoid: air gap at the centred armature (above valve.solenoid.x_max)" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="m [0, 0.1]" start="0.003"/>
    </ScalarVariable>
    <ScalarVariable name="valve.solenoid.V_max" valueReference="153" description="solenoid: amplifier voltage swing at full command, V_1,2 = V_bias +- u V_max" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="V [0, 1e4]" start="12"/>
    </ScalarVariable>
    <ScalarVariable name="valve.solenoid.V_bias" valueReference="154" description="solenoid: bias voltage on both coils (seed 000 Fig. 2.6a)" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="V [0, 1e4]" start="12"/>
    </ScalarVariable>
    <ScalarVariable name="valve.solenoid.m" valueReference="155" description="solenoid: spool and armature mass" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="kg [0, 100]" start="0.05"/>
    </ScalarVariable>
    <ScalarVariable name="valve.solenoid.k_s" valueReference="156" description="solenoid: both centring springs together" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="N/m [0, 1e9]" start="20000"/>
    </ScalarVariable>
    <ScalarVariable name="valve.solenoid.b" valueReference="157" description="solenoid: viscous damping of the spool" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="N.s/m [0, 1e9]" start="40"/>
    </ScalarVariable>
    <ScalarVariable name="valve.solenoid.x_max" valueReference="158" description="solenoid: spool stop (below valve.solenoid.g0)" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="m [0, 0.1]" start="0.001"/>
    </ScalarVariable>
    <ScalarVariable name="valve.solenoid.w" valueReference="159" description="solenoid: port width of all four edges" causality="parameter" variability="fixed" initial="exact">
      <Real declaredType="m [0, 10]" start="0.004"/>
    </ScalarVariable>
    <ScalarVariable name="supply.model" valueReference="0" description="what feeds port P: 1 = ideal_source (p_S and p_T are inputs (an ideal pressure source)); 2 = fixed_pump (fixed-displacement pump with volumetric leakage into the supply volume, relief valve to tank); 3 = compensated_pump (pressure-compensated variable-displacement pump into the supply volume, relief valve to tank)" causality="parameter" variability="fixed" initial="exact">
      <Integer declaredType="SupplyModel" start="1"/>
    </ScalarVariable>
    <ScalarVariable name="control.mode" valueReference="1" description="where the valve command comes from: 1 = open_loop (the valve command u is an input); 2 = pid_feedforward (seed 000 feedforward (eq. 2.21) plus PID (eq. 2.15) on the position demand y_ref, output u); 3 = pi_spool (PI on the position error whose output is a spool-position demand (Hopsan-style), clipped to the spool stroke)" causality="parameter" variability="fixed" initial="exact">
      <Integer declaredType="ControlMode" start="1"/>
    </ScalarVariable>
    <ScalarVariable name="load.causality" valueReference="2" description="how the load model couples to the rod: 1 = force_input (the FMU owns the moving mass load.m and takes the external force F_ext); 2 = motion_input (the external model owns the mass and imposes the rod motion y_in, v_in, and the FMU returns the rod force F_rod)" causality="parameter" variability="fixed" initial="exact">
      <Integer declaredType="LoadCausality" start="1"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="5"/>
      <Unknown index="6"/>
      <Unknown index="7"/>
      <Unknown index="8"/>
      <Unknown index="9"/>
      <Unknown index="10"/>
      <Unknown index="11"/>
      <Unknown index="12"/>
      <Unknown index="32"/>
      <Unknown index="33"/>
      <Unknown index="34"/>
      <Unknown index="35"/>
      <Unknown index="36"/>
      <Unknown index="37"/>
      <Unknown index="59"/>
      <Unknown index="63"/>
      <Unknown index="126"/>
      <Unknown index="127"/>
    </Outputs>
    <Derivatives>
      <Unknown index="65"/>
      <Unknown index="67"/>
      <Unknown index="69"/>
      <Unknown index="71"/>
      <Unknown index="73"/>
      <Unknown index="75"/>
      <Unknown index="77"/>
      <Unknown index="79"/>
      <Unknown index="81"/>
      <Unknown index="83"/>
      <Unknown index="85"/>
      <Unknown index="87"/>
      <Unknown index="89"/>
      <Unknown index="91"/>
      <Unknown index="93"/>
      <Unknown index="95"/>
      <Unknown index="97"/>
      <Unknown index="99"/>
      <Unknown index="101"/>
      <Unknown index="103"/>
      <Unknown index="105"/>
      <Unknown index="107"/>
      <Unknown index="109"/>
      <Unknown index="111"/>
      <Unknown index="113"/>
      <Unknown index="115"/>
      <Unknown index="117"/>
      <Unknown index="119"/>
      <Unknown index="121"/>
      <Unknown index="123"/>
      <Unknown index="125"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="5"/>
      <Unknown index="6"/>
      <Unknown index="7"/>
      <Unknown index="8"/>
      <Unknown index="9"/>
      <Unknown index="10"/>
      <Unknown index="11"/>
      <Unknown index="12"/>
      <Unknown index="32"/>
      <Unknown index="33"/>
      <Unknown index="34"/>
      <Unknown index="35"/>
      <Unknown index="36"/>
      <Unknown index="37"/>
      <Unknown index="59"/>
      <Unknown index="63"/>
      <Unknown index="64"/>
      <Unknown index="65"/>
      <Unknown index="66"/>
      <Unknown index="67"/>
      <Unknown index="68"/>
      <Unknown index="69"/>
      <Unknown index="70"/>
      <Unknown index="71"/>
      <Unknown index="72"/>
      <Unknown index="73"/>
      <Unknown index="74"/>
      <Unknown index="75"/>
      <Unknown index="76"/>
      <Unknown index="77"/>
      <Unknown index="78"/>
      <Unknown index="79"/>
      <Unknown index="80"/>
      <Unknown index="81"/>
      <Unknown index="82"/>
      <Unknown index="83"/>
      <Unknown index="84"/>
      <Unknown index="85"/>
      <Unknown index="86"/>
      <Unknown index="87"/>
      <Unknown index="88"/>
      <Unknown index="89"/>
      <Unknown index="90"/>
      <Unknown index="91"/>
      <Unknown index="92"/>
      <Unknown index="93"/>
      <Unknown index="94"/>
      <Unknown index="95"/>
      <Unknown index="96"/>
      <Unknown index="97"/>
      <Unknown index="98"/>
      <Unknown index="99"/>
      <Unknown index="100"/>
      <Unknown index="101"/>
      <Unknown index="102"/>
      <Unknown index="103"/>
      <Unknown index="104"/>
      <Unknown index="105"/>
      <Unknown index="106"/>
      <Unknown index="107"/>
      <Unknown index="108"/>
      <Unknown index="109"/>
      <Unknown index="110"/>
      <Unknown index="111"/>
      <Unknown index="112"/>
      <Unknown index="113"/>
      <Unknown index="114"/>
      <Unknown index="115"/>
      <Unknown index="116"/>
      <Unknown index="117"/>
      <Unknown index="118"/>
      <Unknown index="119"/>
      <Unknown index="120"/>
      <Unknown index="121"/>
      <Unknown index="122"/>
      <Unknown index="123"/>
      <Unknown index="124"/>
      <Unknown index="125"/>
      <Unknown index="126"/>
      <Unknown index="127"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
