<?xml version="1.0" encoding="UTF-8"?>
<!-- Large pile removal (paper section 3.4): columns joined by U-turns (transit route points
     without sub-tasks), each work point covering its 180 degree sector in parts and layers.
     Long missions: more pauses are tolerated and base moves get more replans. -->
<root BTCPP_format="4" main_tree_to_execute="LargePile">
  <include path="common.xml"/>

  <BehaviorTree ID="LargePile">
    <SubTree ID="GuardedMission" name="large pile" backend="hybrid_astar" replans="3"
             max_cycles="80" dig_retries="3" max_pauses="50" max_pause_msec="180000"/>
  </BehaviorTree>
</root>
