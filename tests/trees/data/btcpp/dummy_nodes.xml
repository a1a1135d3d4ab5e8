<?xml version="1.0" encoding="UTF-8"?>
<!-- The nodes BT.CPP's examples register in C++ (sample_nodes/dummy_nodes), as a palette:
     written for digsite's tests from the IDs and ports the example files use. -->
<root BTCPP_format="4">
  <TreeNodesModel>
    <Condition ID="CheckBattery"/>
    <Condition ID="CheckTemperature"/>
    <Action ID="SayHello"/>
    <Action ID="OpenGripper"/>
    <Action ID="CloseGripper"/>
    <Action ID="SaySomething">
      <input_port name="message" type="std::string"/>
    </Action>
  </TreeNodesModel>
</root>
