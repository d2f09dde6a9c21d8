<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Stair" guid="{8c4e810f-3df3-4a00-8276-176fa3c9f000}"
  description="A counter of whole seconds that ends the run at 9 s (stair.c)" generationDateAndTime="2026-01-01T00:00:00Z"
  variableNamingConvention="structured" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="Stair" canHandleVariableCommunicationStepSize="true"/>
  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.2"/>
  <ModelVariables>
    <ScalarVariable name="counter" valueReference="0" causality="output" variability="discrete"><Integer/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="1"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="1"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
