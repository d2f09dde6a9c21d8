<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Types" guid="{8c4e810f-3df3-4a00-8276-176fa3c9f000}"
  description="Every FMI 2.0 type in and out (types.c)" generationDateAndTime="2026-01-01T00:00:00Z"
  variableNamingConvention="structured" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="Types" canHandleVariableCommunicationStepSize="true"/>
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <SimpleType name="Colors">
      <Enumeration>
        <Item name="red" value="1"/>
        <Item name="green" value="2"/>
        <Item name="blue" value="3"/>
      </Enumeration>
    </SimpleType>
  </TypeDefinitions>
  <DefaultExperiment startTime="0" stopTime="2" stepSize="0.1"/>
  <ModelVariables>
    <ScalarVariable name="p_r" valueReference="0" causality="parameter" variability="fixed"><Real start="2" unit="m"/></ScalarVariable>
    <ScalarVariable name="u_r" valueReference="1" causality="input" variability="continuous"><Real start="0.5" unit="m"/></ScalarVariable>
    <ScalarVariable name="y_r" valueReference="2" causality="output" variability="continuous"><Real unit="m"/></ScalarVariable>
    <ScalarVariable name="fail_at" valueReference="3" causality="parameter" variability="fixed"><Real start="1e300"/></ScalarVariable>
    <ScalarVariable name="p_i" valueReference="0" causality="parameter" variability="fixed"><Integer start="3"/></ScalarVariable>
    <ScalarVariable name="u_i" valueReference="1" causality="input" variability="discrete"><Integer start="7"/></ScalarVariable>
    <ScalarVariable name="y_i" valueReference="2" causality="output" variability="discrete"><Integer/></ScalarVariable>
    <ScalarVariable name="p_e" valueReference="3" causality="parameter" variability="fixed"><Enumeration declaredType="Colors" start="2"/></ScalarVariable>
    <ScalarVariable name="u_e" valueReference="4" causality="input" variability="discrete"><Enumeration declaredType="Colors" start="1"/></ScalarVariable>
    <ScalarVariable name="y_e" valueReference="5" causality="output" variability="discrete"><Enumeration declaredType="Colors"/></ScalarVariable>
    <ScalarVariable name="fail_with" valueReference="6" causality="parameter" variability="fixed"><Integer start="3"/></ScalarVariable>
    <ScalarVariable name="p_b" valueReference="0" causality="parameter" variability="fixed"><Boolean start="false"/></ScalarVariable>
    <ScalarVariable name="u_b" valueReference="1" causality="input" variability="discrete"><Boolean start="true"/></ScalarVariable>
    <ScalarVariable name="y_b" valueReference="2" causality="output" variability="discrete"><Boolean/></ScalarVariable>
    <ScalarVariable name="p_s" valueReference="0" causality="parameter" variability="fixed"><String start="p"/></ScalarVariable>
    <ScalarVariable name="u_s" valueReference="1" causality="input" variability="discrete"><String start="u"/></ScalarVariable>
    <ScalarVariable name="y_s" valueReference="2" causality="output" variability="discrete"><String/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="3"/>
      <Unknown index="7"/>
      <Unknown index="10"/>
      <Unknown index="14"/>
      <Unknown index="17"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="3"/>
      <Unknown index="7"/>
      <Unknown index="10"/>
      <Unknown index="14"/>
      <Unknown index="17"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
