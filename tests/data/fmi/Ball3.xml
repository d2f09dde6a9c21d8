<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Ball3" instantiationToken="{1f7d3c2a-5b4e-4d6f-8a9b-0c1d2e3f4a5b}"
  description="A bouncing ball, FMI 3.0 co-simulation (ball3.c)" generationDateAndTime="2026-01-01T00:00:00Z"
  variableNamingConvention="structured">
  <CoSimulation modelIdentifier="Ball3" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUState="true" canSerializeFMUState="true" hasEventMode="false"/>
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="3" stepSize="0.01"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="h" valueReference="1" causality="output" initial="exact" start="1" unit="m"/>
    <Float64 name="v" valueReference="2" causality="output" initial="exact" start="0" unit="m/s"/>
    <Float64 name="g" valueReference="3" causality="parameter" variability="fixed" start="9.81" unit="m/s2"/>
    <Float64 name="e" valueReference="4" causality="parameter" variability="tunable" start="0.7"/>
    <Float64 name="dt" valueReference="5" causality="parameter" variability="fixed" start="0.001" unit="s"/>
    <Int32 name="bounces" valueReference="6" causality="output" variability="discrete" initial="exact" start="0"/>
    <Int32 name="max_bounces" valueReference="7" causality="parameter" variability="fixed" start="0"/>
    <Int32 name="protest" valueReference="8" causality="parameter" variability="fixed" start="0"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="1"/>
    <Output valueReference="2"/>
    <Output valueReference="6"/>
  </ModelStructure>
</fmiModelDescription>
