<?xml version="1.0" encoding="UTF-8"?>
<!-- Pit (docs/task-kinds.md): route points step backwards along the pit from its rim; at each,
     rectangular cells are dug to their own target heights, dumping beside the pit. -->
<root BTCPP_format="4" main_tree_to_execute="Pit">
  <include path="common.xml"/>

  <BehaviorTree ID="Pit">
    <SubTree ID="GuardedMission" name="pit" backend="hybrid_astar" replans="2"
             max_cycles="40" dig_retries="3" max_pauses="20" max_pause_msec="120000"/>
  </BehaviorTree>
</root>
