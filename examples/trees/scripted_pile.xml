<?xml version="1.0" encoding="UTF-8"?>
<!-- A pile removal written as a tree author would write it for BehaviorTree.CPP 4.10: BT.CPP's
     scripting language (Script, ScriptCondition, _onSuccess), IfThenElse, and SetBlackboard in
     BT.CPP's form (output_key is the entry's name). Run it with
       digsite run examples/paper_pile.yaml (tree option) examples/trees/scripted_pile.xml
     The subtrees MoveToRoutePoint and DigWithRecovery come from digsite's library. -->
<root BTCPP_format="4">
  <include path="../../trees/library/common.xml"/>

  <BehaviorTree ID="ScriptedPile">
    <Sequence name="scripted pile">
      <Script name="limits" code="cycles := 0; max_digs := 400; shallow := false"/>
      <ReactiveSequence name="mission">
        <EStopClear/>
        <RepeatUntil name="every route point">
          <Inverter name="no route point left">
            <NextRoutePoint route_point="{route_point}"/>
          </Inverter>
          <Sequence name="work the route point">
            <SubTree ID="MoveToRoutePoint" route_point="{route_point}"/>
            <RepeatUntil name="every sub-task of the route point">
              <Inverter name="no sub-task left">
                <NextSubtask route_point="{route_point}" subtask="{subtask}"/>
              </Inverter>
              <RepeatUntil name="dig and dump until the end condition holds" max_cycles="60">
                <SubtaskDone subtask="{subtask}"/>
                <Sequence name="one dig-dump cycle">
                  <FindAttackPoint subtask="{subtask}" dig_params="{dig_params}"/>
                  <IfThenElse name="depth for this dig">
                    <ScriptCondition name="digs left?" code="cycles &lt; max_digs &amp;&amp; !shallow"/>
                    <SetBlackboard name="full depth" value="1.0" output_key="penetration_scale"/>
                    <SetBlackboard name="half depth" value="0.5" output_key="penetration_scale"/>
                  </IfThenElse>
                  <SubTree ID="DigWithRecovery" dig_params="{dig_params}"
                           penetration_scale="{penetration_scale}"/>
                  <Dump subtask="{subtask}" _onSuccess="cycles += 1"/>
                </Sequence>
              </RepeatUntil>
            </RepeatUntil>
          </Sequence>
        </RepeatUntil>
      </ReactiveSequence>
      <ScriptCondition name="the scripts counted the dumps" code="cycles &gt; 0"/>
    </Sequence>
  </BehaviorTree>
</root>
