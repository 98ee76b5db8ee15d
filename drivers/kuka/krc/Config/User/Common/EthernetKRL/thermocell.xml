<!-- EthernetKRL channel "thermocell": thermocell's commands in, the robot's answers out.
     Message format: drivers/kuka/krc/README.md and protocols/kuka_eki.hpp.
     As shipped the KRC is the server (thermocell is the client, devices.robot.eki.role:
     client) on port 54600. For the other role set EXTERNAL/TYPE to Server, put
     thermocell's address and port in EXTERNAL and remove INTERNAL/PORT. -->
<ETHERNETKRL>
  <CONFIGURATION>
    <EXTERNAL>
      <TYPE>Client</TYPE>
    </EXTERNAL>
    <INTERNAL>
      <ENVIRONMENT>Program</ENVIRONMENT>
      <BUFFERING Mode="FIFO" Limit="16"/>
      <BUFFSIZE Limit="16384"/>
      <!-- $FLAG[10] is TRUE while thermocell is connected; the program brakes when it drops. -->
      <ALIVE Set_Flag="10"/>
      <IP>192.0.2.10</IP>
      <PORT>54600</PORT>
      <PROTOCOL>TCP</PROTOCOL>
    </INTERNAL>
  </CONFIGURATION>
  <RECEIVE>
    <XML>
      <ELEMENT Tag="Thermocell/Move/@Seq" Type="INT"/>
      <ELEMENT Tag="Thermocell/Move/@Type" Type="STRING"/>
      <ELEMENT Tag="Thermocell/Move/@Base" Type="INT"/>
      <ELEMENT Tag="Thermocell/Move/@Tool" Type="INT"/>
      <ELEMENT Tag="Thermocell/Move/@Vel" Type="REAL"/>
      <ELEMENT Tag="Thermocell/Move/Target/@X" Type="REAL"/>
      <ELEMENT Tag="Thermocell/Move/Target/@Y" Type="REAL"/>
      <ELEMENT Tag="Thermocell/Move/Target/@Z" Type="REAL"/>
      <ELEMENT Tag="Thermocell/Move/Target/@A" Type="REAL"/>
      <ELEMENT Tag="Thermocell/Move/Target/@B" Type="REAL"/>
      <ELEMENT Tag="Thermocell/Move/Target/@C" Type="REAL"/>
      <ELEMENT Tag="Thermocell/Move" Set_Flag="11"/>
      <ELEMENT Tag="Thermocell/Stop/@Seq" Type="INT"/>
      <ELEMENT Tag="Thermocell/Stop" Set_Flag="12"/>
      <ELEMENT Tag="Thermocell/State/@Seq" Type="INT"/>
      <ELEMENT Tag="Thermocell/State" Set_Flag="13"/>
    </XML>
  </RECEIVE>
  <SEND>
    <XML>
      <ELEMENT Tag="Robot/Accepted/@Seq"/>
      <ELEMENT Tag="Robot/InPosition/@Seq"/>
      <ELEMENT Tag="Robot/InPosition/Pos/@X"/>
      <ELEMENT Tag="Robot/InPosition/Pos/@Y"/>
      <ELEMENT Tag="Robot/InPosition/Pos/@Z"/>
      <ELEMENT Tag="Robot/InPosition/Pos/@A"/>
      <ELEMENT Tag="Robot/InPosition/Pos/@B"/>
      <ELEMENT Tag="Robot/InPosition/Pos/@C"/>
      <ELEMENT Tag="Robot/InPosition/Axis/@A1"/>
      <ELEMENT Tag="Robot/InPosition/Axis/@A2"/>
      <ELEMENT Tag="Robot/InPosition/Axis/@A3"/>
      <ELEMENT Tag="Robot/InPosition/Axis/@A4"/>
      <ELEMENT Tag="Robot/InPosition/Axis/@A5"/>
      <ELEMENT Tag="Robot/InPosition/Axis/@A6"/>
      <ELEMENT Tag="Robot/Error/@Seq"/>
      <ELEMENT Tag="Robot/Error/@Code"/>
      <ELEMENT Tag="Robot/Error"/>
      <ELEMENT Tag="Robot/State/@Mode"/>
      <ELEMENT Tag="Robot/State/@Drives"/>
      <ELEMENT Tag="Robot/State/@Program"/>
      <ELEMENT Tag="Robot/State/@EStop"/>
    </XML>
  </SEND>
</ETHERNETKRL>
