<?xml version="1.0" encoding="UTF-8"?>
<!-- Backfill (docs/task-kinds.md): route points step forwards beside the trench; at each, the
     spoil heap is cut in layers into the trench, then the trench is cut back to grade. -->
<root BTCPP_format="4" main_tree_to_execute="Backfill">
  <include path="common.xml"/>

  <BehaviorTree ID="Backfill">
    <SubTree ID="GuardedMission" name="backfill" backend="hybrid_astar" replans="2"
             max_cycles="40" dig_retries="3" max_pauses="20" max_pause_msec="120000"/>
  </BehaviorTree>
</root>
