<?xml version="1.0" encoding="UTF-8"?>
<!-- Grade (docs/task-kinds.md): route points step backwards along the pad; at each, the cells
     above the design fill the lows, then every cell is cut back to grade. -->
<root BTCPP_format="4">
  <include path="common.xml"/>

  <BehaviorTree ID="Grade">
    <SubTree ID="GuardedMission" name="grade" backend="hybrid_astar" replans="2"
             move_timeout_msec="300000" max_cycles="40" dig_retries="3"
             dig_timeout_msec="90000" max_pauses="20" max_pause_msec="120000"/>
  </BehaviorTree>
</root>
