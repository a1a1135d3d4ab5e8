<?xml version="1.0" encoding="UTF-8"?>
<!-- Pile removal (paper section 3.3): route points step forwards into the pile; at each,
     sector sub-tasks are dug down to the target height. -->
<root BTCPP_format="4" main_tree_to_execute="Pile">
  <include path="common.xml"/>

  <BehaviorTree ID="Pile">
    <SubTree ID="GuardedMission" name="pile" backend="hybrid_astar" replans="2" max_cycles="60"
             dig_retries="3" max_pauses="20" max_pause_msec="120000"/>
  </BehaviorTree>
</root>
