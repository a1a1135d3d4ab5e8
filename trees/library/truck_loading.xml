<?xml version="1.0" encoding="UTF-8"?>
<!-- Truck loading (paper section 4.1.3, truck-dump mode): the excavator digs, waits with a
     full bucket until the fleet spots a truck at it, and dumps into the bed. -->
<root BTCPP_format="4" main_tree_to_execute="LoadTrucks">
  <include path="common.xml"/>

  <BehaviorTree ID="LoadTrucks">
    <ReactiveSequence name="truck loading">
      <EStopClear/>
      <PauseUnless name="pause while localisation or LiDAR is lost" max_pauses="30"
                   max_pause_msec="120000">
        <LocalisationHealthy max_age_s="0.5"/>
        <LidarAlive max_age_s="0.5"/>
        <RepeatUntil name="every route point">
          <Inverter name="no route point left">
            <NextRoutePoint route_point="{route_point}"/>
          </Inverter>
          <Sequence name="load at the route point">
            <SubTree ID="MoveToRoutePoint" route_point="{route_point}" replans="2"/>
            <RepeatUntil name="every sub-task of the route point">
              <Inverter name="no sub-task left">
                <NextSubtask route_point="{route_point}" subtask="{subtask}"/>
              </Inverter>
              <SubTree ID="TruckLoading" subtask="{subtask}" max_cycles="120" dig_retries="3"
                       truck_waits="3"/>
            </RepeatUntil>
          </Sequence>
        </RepeatUntil>
      </PauseUnless>
    </ReactiveSequence>
  </BehaviorTree>
</root>
