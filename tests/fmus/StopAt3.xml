<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="StopAt3" instantiationToken="{5e6f0a1c-0000-4000-8000-000000000003}" description="asks to terminate the simulation at stop_time (tests/fmus/stop_at3.c)">
  <CoSimulation modelIdentifier="StopAt3" canHandleVariableCommunicationStepSize="true"/>
  <DefaultExperiment startTime="0.0" stopTime="2.0" stepSize="0.005"/>
  <ModelVariables>
    <Float64 name="stop_time" valueReference="0" causality="parameter" variability="fixed" start="1.0"/>
    <Float64 name="count" valueReference="1" causality="output"/>
    <Float64 name="time" valueReference="2" causality="independent" variability="continuous"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="1" dependencies=""/>
    <InitialUnknown valueReference="1" dependencies=""/>
  </ModelStructure>
</fmiModelDescription>
