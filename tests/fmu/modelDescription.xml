<?xml version="1.0" encoding="UTF-8"?>
<!-- The test plant three_tanks.c: three tanks in series, FMI 3.0 co-simulation, fixed internal step. -->
<fmiModelDescription fmiVersion="3.0" modelName="three_tanks" instantiationToken="{3a7b2c1d-0000-4000-8000-74616e6b7333}"
    description="Three tanks in series with a pump lag (tankhil FMU import test)" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="three_tanks" canHandleVariableCommunicationStepSize="false"
      fixedInternalStepSize="0.001" hasEventMode="false"/>
  <UnitDefinitions>
    <Unit name="s"/>
    <Unit name="cm"/>
    <Unit name="cm3/s"/>
  </UnitDefinitions>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous" unit="s"/>
    <Float64 name="pump.q_set" valueReference="1" causality="input" variability="continuous" unit="cm3/s" start="0"/>
    <Float64 name="drain.upper" valueReference="2" causality="input" variability="continuous" unit="cm3/s" start="0"/>
    <Float64 name="drain.middle" valueReference="3" causality="input" variability="continuous" unit="cm3/s" start="0"/>
    <Float64 name="level.upper" valueReference="4" causality="output" variability="continuous" unit="cm"/>
    <Float64 name="level.middle" valueReference="5" causality="output" variability="continuous" unit="cm"/>
    <Float64 name="level.lower" valueReference="6" causality="output" variability="continuous" unit="cm"/>
    <Float64 name="pump.q" valueReference="7" causality="output" variability="continuous" unit="cm3/s"/>
    <Float64 name="upper.h0" valueReference="8" causality="parameter" variability="fixed" unit="cm" start="13.5"/>
    <Float64 name="middle.h0" valueReference="9" causality="parameter" variability="fixed" unit="cm" start="9"/>
    <Float64 name="lower.h0" valueReference="10" causality="parameter" variability="fixed" unit="cm" start="4.5"/>
    <Float64 name="pump.q0" valueReference="11" causality="parameter" variability="fixed" unit="cm3/s" start="94.97"/>
    <Float64 name="fail.at" valueReference="12" causality="parameter" variability="fixed" unit="s" start="0"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="4"/>
    <Output valueReference="5"/>
    <Output valueReference="6"/>
    <Output valueReference="7"/>
    <InitialUnknown valueReference="4"/>
    <InitialUnknown valueReference="5"/>
    <InitialUnknown valueReference="6"/>
    <InitialUnknown valueReference="7"/>
  </ModelStructure>
</fmiModelDescription>
