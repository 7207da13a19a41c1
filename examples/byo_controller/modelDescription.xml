<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="NlcOuterC" guid="{5d3c1f4e-8a0b-4c1e-9f6a-2b7d9e0c4a11}"
  description="NLC outer loop (eqs. 3.3, 3.8) written in C: yref = asin(sat(-K1 eta1 - K2 eta2))"
  generationTool="hand-written C (examples/byo_controller)" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="NlcOuterC" canHandleVariableCommunicationStepSize="true"
    canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true"
    canGetAndSetFMUstate="false" canSerializeFMUstate="false" providesDirectionalDerivative="false"/>
  <UnitDefinitions>
    <Unit name="rad"/>
    <Unit name="rad/s"/>
    <Unit name="kg.m2"/>
  </UnitDefinitions>
  <DefaultExperiment startTime="0.0" stopTime="10.0" stepSize="0.005"/>
  <ModelVariables>
    <ScalarVariable name="phi" valueReference="0" causality="input" variability="continuous" description="pendulum angle">
      <Real start="0.0" unit="rad"/>
    </ScalarVariable>
    <ScalarVariable name="phid" valueReference="1" causality="input" variability="continuous" description="pendulum velocity">
      <Real start="0.0" unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="psi" valueReference="2" causality="input" variability="continuous" description="arm angle">
      <Real start="0.0" unit="rad"/>
    </ScalarVariable>
    <ScalarVariable name="psid" valueReference="3" causality="input" variability="continuous" description="arm velocity">
      <Real start="0.0" unit="rad/s"/>
    </ScalarVariable>
    <ScalarVariable name="yref" valueReference="4" causality="output" variability="continuous" initial="calculated" description="pendulum-angle reference for the inner loop">
      <Real unit="rad"/>
    </ScalarVariable>
    <ScalarVariable name="lam" valueReference="5" causality="output" variability="continuous" initial="calculated" description="lambda = sin(yref)">
      <Real/>
    </ScalarVariable>
    <ScalarVariable name="K1" valueReference="6" causality="parameter" variability="fixed" initial="exact" description="gain on eta1 (poles -1, -1.5: 1.5 / g2)">
      <Real start="4.166666666666667"/>
    </ScalarVariable>
    <ScalarVariable name="K2" valueReference="7" causality="parameter" variability="fixed" initial="exact" description="gain on eta2 (2.5 / g2)">
      <Real start="6.944444444444445"/>
    </ScalarVariable>
    <ScalarVariable name="J" valueReference="8" causality="parameter" variability="fixed" initial="exact" description="J of eq. 3.3">
      <Real start="0.0185" unit="kg.m2" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="J2" valueReference="9" causality="parameter" variability="fixed" initial="exact" description="J2 of eq. 3.3">
      <Real start="0.019" unit="kg.m2" min="0"/>
    </ScalarVariable>
    <ScalarVariable name="lambda_max" valueReference="10" causality="parameter" variability="fixed" initial="exact" description="saturation of lambda before asin, in (0, 1)">
      <Real start="0.7"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="5" dependencies="1 2 3 4"/>
      <Unknown index="6" dependencies="1 2 3 4"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="5" dependencies="1 2 3 4"/>
      <Unknown index="6" dependencies="1 2 3 4"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
