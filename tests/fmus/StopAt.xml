<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="StopAt" guid="{5e6f0a1c-0000-4000-8000-000000000001}" description="asks to terminate the simulation at stop_time (tests/fmus/stop_at.c)" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="StopAt" canHandleVariableCommunicationStepSize="true"/>
  <DefaultExperiment startTime="0.0" stopTime="2.0" stepSize="0.005"/>
  <ModelVariables>
    <ScalarVariable name="stop_time" valueReference="0" causality="parameter" variability="fixed"><Real start="1.0"/></ScalarVariable>
    <ScalarVariable name="count" valueReference="1" causality="output"><Real/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs><Unknown index="2" dependencies=""/></Outputs>
    <InitialUnknowns><Unknown index="2" dependencies=""/></InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
