<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Status" guid="{5a7e1c2b-0b7d-4c2e-9d1f-6b2f3e4d5c6a}"
                     description="y = u + 1; from fail_at on, fmi2DoStep returns the status set"
                     generationTool="tests/fmus/status" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="Status" canHandleVariableCommunicationStepSize="true"/>
  <LogCategories>
    <Category name="logAll"/>
  </LogCategories>
  <ModelVariables>
    <ScalarVariable name="fail_at" valueReference="0" causality="parameter" variability="fixed">
      <Real start="1"/>
    </ScalarVariable>
    <ScalarVariable name="status" valueReference="1" causality="parameter" variability="fixed"
                    description="0 ok, 1 warning, 2 discard, 3 error, 4 fatal">
      <Integer start="0"/>
    </ScalarVariable>
    <ScalarVariable name="u" valueReference="2" causality="input">
      <Real start="0"/>
    </ScalarVariable>
    <ScalarVariable name="y" valueReference="3" causality="output">
      <Real/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="4"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="4"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
