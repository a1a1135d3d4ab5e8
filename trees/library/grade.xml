<?xml version="1.0" encoding="UTF-8"?>
<!-- Grade (docs/task-kinds.md): route points step backwards along the pad; at each, the cells
     above the design fill the lows, then every cell is cut back to grade. -->
<root BTCPP_format="4" main_tree_to_execute="Grade">
  <include path="common.xml"/>

  <BehaviorTree ID="Grade">
    <SubTree ID="GuardedMission" name="grade" backend="hybrid_astar" replans="2"
             max_cycles="40" dig_retries="3" max_pauses="20" max_pause_msec="120000"/>
  </BehaviorTree>
</root>
