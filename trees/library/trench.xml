<?xml version="1.0" encoding="UTF-8"?>
<!-- Trench (paper section 3.2): route points step backwards along the trench; at each, one
     rectangular sub-task is dug to the target height, dumping beside the trench. -->
<root BTCPP_format="4" main_tree_to_execute="Trench">
  <include path="common.xml"/>

  <BehaviorTree ID="Trench">
    <SubTree ID="GuardedMission" name="trench" backend="hybrid_astar" replans="2"
             max_cycles="40" dig_retries="3" max_pauses="20" max_pause_msec="120000"/>
  </BehaviorTree>
</root>
