<!-- RSI ETHERNET object configuration for thermocell (RSI 3.x / 4.x, KR C4).
     IP_NUMBER and PORT: where thermocell listens (devices.robot.rsi.host/.port).
     SENTYPE must equal devices.robot.rsi.sensor_type. The robot sends RIst, RSol,
     AIPos, ASPos and Delay every cycle; thermocell answers with RKorr (zero unless
     corrections are enabled), Stop and Digout, echoing the IPOC. -->
<ROOT>
  <CONFIG>
    <IP_NUMBER>192.0.2.1</IP_NUMBER>
    <PORT>49152</PORT>
    <SENTYPE>ImFree</SENTYPE>
    <ONLYSEND>FALSE</ONLYSEND>
  </CONFIG>
  <SEND>
    <ELEMENTS>
      <ELEMENT TAG="DEF_RIst" TYPE="DOUBLE" INDX="INTERNAL"/>
      <ELEMENT TAG="DEF_RSol" TYPE="DOUBLE" INDX="INTERNAL"/>
      <ELEMENT TAG="DEF_AIPos" TYPE="DOUBLE" INDX="INTERNAL"/>
      <ELEMENT TAG="DEF_ASPos" TYPE="DOUBLE" INDX="INTERNAL"/>
      <ELEMENT TAG="DEF_Delay" TYPE="LONG" INDX="INTERNAL"/>
      <ELEMENT TAG="Digin" TYPE="LONG" INDX="1"/>
    </ELEMENTS>
  </SEND>
  <RECEIVE>
    <ELEMENTS>
      <ELEMENT TAG="RKorr.X" TYPE="DOUBLE" INDX="1" HOLDON="0"/>
      <ELEMENT TAG="RKorr.Y" TYPE="DOUBLE" INDX="2" HOLDON="0"/>
      <ELEMENT TAG="RKorr.Z" TYPE="DOUBLE" INDX="3" HOLDON="0"/>
      <ELEMENT TAG="RKorr.A" TYPE="DOUBLE" INDX="4" HOLDON="0"/>
      <ELEMENT TAG="RKorr.B" TYPE="DOUBLE" INDX="5" HOLDON="0"/>
      <ELEMENT TAG="RKorr.C" TYPE="DOUBLE" INDX="6" HOLDON="0"/>
      <ELEMENT TAG="Stop" TYPE="BOOL" INDX="7" HOLDON="0"/>
      <ELEMENT TAG="Digout" TYPE="LONG" INDX="8" HOLDON="1"/>
    </ELEMENTS>
  </RECEIVE>
</ROOT>
