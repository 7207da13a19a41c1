<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="NlcOuterC3" instantiationToken="{0b6f2a7e-3c1d-4e58-9a40-7d2c5e8f1b63}"
  description="NLC outer loop (eqs. 3.3, 3.8) written in C, FMI 3.0: yref = asin(sat(-K1 eta1 - K2 eta2))"
  generationTool="hand-written C (examples/byo_controller)" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="NlcOuterC3" canHandleVariableCommunicationStepSize="true"
    canBeInstantiatedOnlyOncePerProcess="false" canGetAndSetFMUState="false" canSerializeFMUState="false"
    providesDirectionalDerivatives="false" providesAdjointDerivatives="false" hasEventMode="false"/>
  <UnitDefinitions>
    <Unit name="rad"/>
    <Unit name="rad/s"/>
    <Unit name="kg.m2"/>
  </UnitDefinitions>
  <DefaultExperiment startTime="0.0" stopTime="10.0" stepSize="0.005"/>
  <ModelVariables>
    <Float64 name="time" valueReference="11" causality="independent" variability="continuous" description="simulation time"/>
    <Float64 name="phi" valueReference="0" causality="input" variability="continuous" start="0.0" unit="rad" description="pendulum angle"/>
    <Float64 name="phid" valueReference="1" causality="input" variability="continuous" start="0.0" unit="rad/s" description="pendulum velocity"/>
    <Float64 name="psi" valueReference="2" causality="input" variability="continuous" start="0.0" unit="rad" description="arm angle"/>
    <Float64 name="psid" valueReference="3" causality="input" variability="continuous" start="0.0" unit="rad/s" description="arm velocity"/>
    <Float64 name="yref" valueReference="4" causality="output" variability="continuous" initial="calculated" unit="rad" description="pendulum-angle reference for the inner loop"/>
    <Float64 name="lam" valueReference="5" causality="output" variability="continuous" initial="calculated" description="lambda = sin(yref)"/>
    <Float64 name="K1" valueReference="6" causality="parameter" variability="fixed" start="4.166666666666667" description="gain on eta1 (poles -1, -1.5: 1.5 / g2)"/>
    <Float64 name="K2" valueReference="7" causality="parameter" variability="fixed" start="6.944444444444445" description="gain on eta2 (2.5 / g2)"/>
    <Float64 name="J" valueReference="8" causality="parameter" variability="fixed" start="0.0185" unit="kg.m2" min="0" description="J of eq. 3.3"/>
    <Float64 name="J2" valueReference="9" causality="parameter" variability="fixed" start="0.019" unit="kg.m2" min="0" description="J2 of eq. 3.3"/>
    <Float64 name="lambda_max" valueReference="10" causality="parameter" variability="fixed" start="0.7" description="saturation of lambda before asin, in (0, 1)"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="4" dependencies="0 1 2 3"/>
    <Output valueReference="5" dependencies="0 1 2 3"/>
    <InitialUnknown valueReference="4" dependencies="0 1 2 3"/>
    <InitialUnknown valueReference="5" dependencies="0 1 2 3"/>
  </ModelStructure>
</fmiModelDescription>
