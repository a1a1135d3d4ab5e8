<?xml version="1.0" encoding="UTF-8"?>
<!-- Subtrees shared by the task trees. Their ports (and defaults) are declared in the
     TreeNodesModel below, so a caller writes only what it changes. Only integer parameters
     (int ports) pass through SubTree ports: BehaviorTree.CPP 4.9.1+ types a numeric SubTree
     literal `int` and refuses it on an unsigned (Timeout msec) or double port, so the time
     limits are literals on the nodes themselves. -->
<root BTCPP_format="4" main_tree_to_execute="DefaultMission">

  <!-- The mission with every default (what BT.CPP's createTreeFromFile runs for this file). -->
  <BehaviorTree ID="DefaultMission">
    <SubTree ID="GuardedMission" name="mission with the defaults"/>
  </BehaviorTree>

  <!-- Drive to one route point; a blocked path replans (bounded), the whole move is timed. -->
  <BehaviorTree ID="MoveToRoutePoint">
    <Timeout name="reach the route point in time" msec="600000">
      <RecoveryNode name="drive to the route point" number_of_retries="{replans}">
        <BaseMove route_point="{route_point}" backend="{backend}"/>
        <Replan route_point="{route_point}"/>
      </RecoveryNode>
    </Timeout>
  </BehaviorTree>

  <!-- One dig: a stalled dig retries shallower (ReduceDepth), bounded and timed. -->
  <BehaviorTree ID="DigWithRecovery">
    <Timeout name="dig in time" msec="90000">
      <RecoveryNode name="dig" number_of_retries="{retries}">
        <Dig dig_params="{dig_params}" penetration_scale="{penetration_scale}"/>
        <ReduceDepth penetration_scale="{penetration_scale}"/>
      </RecoveryNode>
    </Timeout>
  </BehaviorTree>

  <!-- The paper's Algorithm 1: dig and dump until the sub-task's end condition holds. -->
  <BehaviorTree ID="MaterialRemoval">
    <RepeatUntil name="dig and dump until the end condition holds" max_cycles="{max_cycles}">
      <SubtaskDone subtask="{subtask}"/>
      <Sequence name="one dig-dump cycle">
        <FindAttackPoint subtask="{subtask}" dig_params="{dig_params}"/>
        <SetBlackboard name="dig at full depth" value="1.0" output_key="penetration_scale"/>
        <SubTree ID="DigWithRecovery" dig_params="{dig_params}"
                 penetration_scale="{penetration_scale}" retries="{dig_retries}"/>
        <Dump subtask="{subtask}"/>
      </Sequence>
    </RepeatUntil>
  </BehaviorTree>

  <!-- Algorithm 1 in truck-dump mode: with a full bucket, wait for a spotted truck. -->
  <BehaviorTree ID="TruckLoading">
    <RepeatUntil name="load trucks until the end condition holds" max_cycles="{max_cycles}">
      <SubtaskDone subtask="{subtask}"/>
      <Sequence name="one dig-load cycle">
        <FindAttackPoint subtask="{subtask}" dig_params="{dig_params}"/>
        <SetBlackboard name="dig at full depth" value="1.0" output_key="penetration_scale"/>
        <SubTree ID="DigWithRecovery" dig_params="{dig_params}"
                 penetration_scale="{penetration_scale}" retries="{dig_retries}"/>
        <RetryUntilSuccessful name="get a truck" num_attempts="{truck_waits}">
          <WaitForTruck timeout_s="600" truck="{truck}"/>
        </RetryUntilSuccessful>
        <Dump subtask="{subtask}" truck="{truck}"/>
      </Sequence>
    </RepeatUntil>
  </BehaviorTree>

  <!-- Every sub-task of one route point, in plan order (transit points have none). -->
  <BehaviorTree ID="WorkRoutePoint">
    <Sequence name="work the route point">
      <SubTree ID="MoveToRoutePoint" route_point="{route_point}" backend="{backend}"
               replans="{replans}"/>
      <RepeatUntil name="every sub-task of the route point">
        <Inverter name="no sub-task left">
          <NextSubtask route_point="{route_point}" subtask="{subtask}"/>
        </Inverter>
        <SubTree ID="MaterialRemoval" subtask="{subtask}" max_cycles="{max_cycles}"
                 dig_retries="{dig_retries}"/>
      </RepeatUntil>
    </Sequence>
  </BehaviorTree>

  <!-- Guards around a whole mission: an e-stop aborts (cancelling every motion); lost
       localisation or LiDAR pauses the work until it is back (bounded). -->
  <BehaviorTree ID="GuardedMission">
    <ReactiveSequence name="mission">
      <EStopClear/>
      <PauseUnless name="pause while localisation or LiDAR is lost"
                   max_pauses="{max_pauses}" max_pause_msec="{max_pause_msec}">
        <LocalisationHealthy max_age_s="0.5"/>
        <LidarAlive max_age_s="0.5"/>
        <RepeatUntil name="every route point">
          <Inverter name="no route point left">
            <NextRoutePoint route_point="{route_point}"/>
          </Inverter>
          <SubTree ID="WorkRoutePoint" route_point="{route_point}" backend="{backend}"
                   replans="{replans}" max_cycles="{max_cycles}" dig_retries="{dig_retries}"/>
        </RepeatUntil>
      </PauseUnless>
    </ReactiveSequence>
  </BehaviorTree>

  <TreeNodesModel>
    <SubTree ID="MoveToRoutePoint">
      <input_port name="route_point"/>
      <input_port name="backend" default="hybrid_astar"/>
      <input_port name="replans" default="2"/>
    </SubTree>
    <SubTree ID="DigWithRecovery">
      <input_port name="dig_params"/>
      <inout_port name="penetration_scale"/>
      <input_port name="retries" default="3"/>
    </SubTree>
    <SubTree ID="MaterialRemoval">
      <input_port name="subtask"/>
      <input_port name="max_cycles" default="60"/>
      <input_port name="dig_retries" default="3"/>
    </SubTree>
    <SubTree ID="TruckLoading">
      <input_port name="subtask"/>
      <input_port name="max_cycles" default="60"/>
      <input_port name="dig_retries" default="3"/>
      <input_port name="truck_waits" default="3"/>
    </SubTree>
    <SubTree ID="WorkRoutePoint">
      <input_port name="route_point"/>
      <input_port name="backend" default="hybrid_astar"/>
      <input_port name="replans" default="2"/>
      <input_port name="max_cycles" default="60"/>
      <input_port name="dig_retries" default="3"/>
    </SubTree>
    <SubTree ID="GuardedMission">
      <input_port name="backend" default="hybrid_astar"/>
      <input_port name="replans" default="2"/>
      <input_port name="max_cycles" default="60"/>
      <input_port name="dig_retries" default="3"/>
      <input_port name="max_pauses" default="20"/>
      <input_port name="max_pause_msec" default="120000"/>
    </SubTree>
  </TreeNodesModel>
</root>
