<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Types3" instantiationToken="{3c0b5f4e-2a6d-4c8e-9f10-7a3e5d2b1c30}"
  description="Every FMI 3.0 type in and out, arrays and Binary (types3.c)" generationDateAndTime="2026-01-01T00:00:00Z"
  variableNamingConvention="structured">
  <CoSimulation modelIdentifier="Types3" canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUState="true" canSerializeFMUState="true" providesIntermediateUpdate="false"
    canReturnEarlyAfterIntermediateUpdate="false" hasEventMode="false"/>
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <EnumerationType name="Colors">
      <Item name="red" value="1"/>
      <Item name="green" value="2"/>
      <Item name="blue" value="3"/>
    </EnumerationType>
  </TypeDefinitions>
  <DefaultExperiment startTime="0" stopTime="2" stepSize="0.1"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="p_f64" valueReference="1" causality="parameter" variability="fixed" start="2" unit="m"/>
    <Float64 name="u_f64" valueReference="2" causality="input" start="0.5" unit="m"/>
    <Float64 name="y_f64" valueReference="3" causality="output" unit="m"/>
    <Float32 name="u_f32" valueReference="4" causality="input" start="0.1"/>
    <Float32 name="y_f32" valueReference="5" causality="output"/>
    <Int8 name="u_i8" valueReference="6" causality="input" variability="discrete" start="-7"/>
    <Int8 name="y_i8" valueReference="7" causality="output" variability="discrete"/>
    <UInt8 name="u_u8" valueReference="8" causality="input" variability="discrete" start="250"/>
    <UInt8 name="y_u8" valueReference="9" causality="output" variability="discrete"/>
    <Int16 name="u_i16" valueReference="10" causality="input" variability="discrete" start="-300"/>
    <Int16 name="y_i16" valueReference="11" causality="output" variability="discrete"/>
    <UInt16 name="u_u16" valueReference="12" causality="input" variability="discrete" start="60000"/>
    <UInt16 name="y_u16" valueReference="13" causality="output" variability="discrete"/>
    <Int32 name="u_i32" valueReference="14" causality="input" variability="discrete" start="-100000"/>
    <Int32 name="y_i32" valueReference="15" causality="output" variability="discrete"/>
    <UInt32 name="u_u32" valueReference="16" causality="input" variability="discrete" start="4000000000"/>
    <UInt32 name="y_u32" valueReference="17" causality="output" variability="discrete"/>
    <Int64 name="u_i64" valueReference="18" causality="input" variability="discrete" start="-1099511627776"/>
    <Int64 name="y_i64" valueReference="19" causality="output" variability="discrete"/>
    <UInt64 name="u_u64" valueReference="20" causality="input" variability="discrete" start="1125899906842624"/>
    <UInt64 name="y_u64" valueReference="21" causality="output" variability="discrete"/>
    <Boolean name="u_b" valueReference="22" causality="input" variability="discrete" start="true"/>
    <Boolean name="y_b" valueReference="23" causality="output" variability="discrete"/>
    <Enumeration name="u_e" valueReference="24" declaredType="Colors" causality="input" variability="discrete" start="1"/>
    <Enumeration name="y_e" valueReference="25" declaredType="Colors" causality="output" variability="discrete"/>
    <Int32 name="k" valueReference="26" causality="parameter" variability="fixed" start="1000"/>
    <Float64 name="u_a" valueReference="27" causality="input" start="1 2 3 4 5 6"><Dimension start="2"/><Dimension start="3"/></Float64>
    <Float64 name="y_a" valueReference="28" causality="output"><Dimension start="2"/><Dimension start="3"/></Float64>
    <Int32 name="y_ia" valueReference="29" causality="output" variability="discrete"><Dimension start="3"/></Int32>
    <String name="p_s" valueReference="30" causality="parameter" variability="fixed"><Start value="p"/></String>
    <String name="u_s" valueReference="31" causality="input" variability="discrete"><Start value="u"/></String>
    <String name="y_s" valueReference="32" causality="output" variability="discrete"/>
    <Binary name="p_bin" valueReference="33" causality="parameter" variability="fixed"><Start value="ab"/></Binary>
    <Binary name="u_bin" valueReference="34" causality="input" variability="discrete"><Start value="0102"/></Binary>
    <Binary name="y_bin" valueReference="35" causality="output" variability="discrete"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="3"/>
    <Output valueReference="5"/>
    <Output valueReference="7"/>
    <Output valueReference="9"/>
    <Output valueReference="11"/>
    <Output valueReference="13"/>
    <Output valueReference="15"/>
    <Output valueReference="17"/>
    <Output valueReference="19"/>
    <Output valueReference="21"/>
    <Output valueReference="23"/>
    <Output valueReference="25"/>
    <Output valueReference="28"/>
    <Output valueReference="29"/>
    <Output valueReference="32"/>
    <Output valueReference="35"/>
    <InitialUnknown valueReference="3"/>
    <InitialUnknown valueReference="5"/>
    <InitialUnknown valueReference="7"/>
    <InitialUnknown valueReference="9"/>
    <InitialUnknown valueReference="11"/>
    <InitialUnknown valueReference="13"/>
    <InitialUnknown valueReference="15"/>
    <InitialUnknown valueReference="17"/>
    <InitialUnknown valueReference="19"/>
    <InitialUnknown valueReference="21"/>
    <InitialUnknown valueReference="23"/>
    <InitialUnknown valueReference="25"/>
    <InitialUnknown valueReference="28"/>
    <InitialUnknown valueReference="29"/>
    <InitialUnknown valueReference="32"/>
    <InitialUnknown valueReference="35"/>
  </ModelStructure>
</fmiModelDescription>
