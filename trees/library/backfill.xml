<?xml version="1.0" encoding="UTF-8"?>
<!-- Backfill (docs/task-kinds.md): route points step forwards beside the trench; at each, the
     spoil heap is cut in layers into the trench, then the trench is cut back to grade. -->
<root BTCPP_format="4">
  <include path="common.xml"/>

  <BehaviorTree ID="Backfill">
    <SubTree ID="GuardedMission" name="backfill" backend="hybrid_astar" replans="2"
             move_timeout_msec="300000" max_cycles="40" dig_retries="3"
             dig_timeout_msec="90000" max_pauses="20" max_pause_msec="120000"/>
  </BehaviorTree>
</root>
