<?xml version='1.0' encoding='UTF-8'?>
<!-- PlotJuggler layout of piezo_force_control (live topics or a bag of bag_recorder).
     Open: ros2 run plotjuggler plotjuggler -l <share>/piezo_force_control/config/viewers/plotjuggler.xml
     Time axis: the header stamps of the messages (every per-step message is stamped with its step). -->
<root>
 <tabbed_widget name="Main Window" parent="main_window">
  <Tab containers="1" tab_name="force control">
   <Container>
    <DockSplitter orientation="-" count="4" sizes="0.25;0.25;0.25;0.25">
     <DockArea name="force (N): measured, true, setpoint">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0" right="1" bottom="0" top="0.06"/>
       <limitY/>
       <curve name="/force/wrench/force/z" color="#1f77b4"/>
       <curve name="/sim/contact_force/wrench/force/z" color="#2ca02c"/>
       <curve name="/force_setpoint/data" color="#d62728"/>
      </plot>
     </DockArea>
     <DockArea name="disturbance (N): estimate used vs true">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0" right="1" bottom="-0.3" top="0.3"/>
       <limitY/>
       <curve name="/command/vector/z" color="#ff7f0e"/>
       <curve name="/sim/disturbance/wrench/force/z" color="#9467bd"/>
      </plot>
     </DockArea>
     <DockArea name="control effort T (N)">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0" right="1" bottom="0" top="5"/>
       <limitY/>
       <curve name="/command/vector/y" color="#8c564b"/>
      </plot>
     </DockArea>
     <DockArea name="voltage (V)">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0" right="1" bottom="-20" top="120"/>
       <limitY/>
       <curve name="/command/vector/x" color="#e377c2"/>
      </plot>
     </DockArea>
    </DockSplitter>
   </Container>
  </Tab>
  <currentTabIndex index="0"/>
 </tabbed_widget>
 <use_relative_time_offset enabled="1"/>
 <Plugins>
  <plugin ID="DataLoad ROS2 bags">
   <use_header_stamp value="true"/>
   <discard_large_arrays value="true"/>
   <max_array_size value="100"/>
   <boolean_strings_to_number value="true"/>
   <remove_suffix_from_strings value="true"/>
  </plugin>
  <plugin ID="ROS2 Topic Subscriber">
   <use_header_stamp value="true"/>
   <discard_large_arrays value="true"/>
   <max_array_size value="100"/>
   <boolean_strings_to_number value="true"/>
   <remove_suffix_from_strings value="true"/>
   <selected_topics value="/force;/command;/force_setpoint;/sim/contact_force;/sim/disturbance;/joint_states"/>
  </plugin>
 </Plugins>
</root>
