<?xml version="1.0" encoding="UTF-8"?>
<!-- trackwear demo route. Arterial: 2 lanes per direction, 70 km/h (19.44 m/s), eastbound EB0..EB5 is
     the train route (route.toml [sumo] route_edges), westbound WB0..WB5. Cross streets: 1 lane per
     direction, 50 km/h (13.89 m/s), Nk_in/Sk_in towards junction Jk, Nk_out/Sk_out away from it. -->
<edges xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/edges_file.xsd">
    <edge id="EB0" from="W" to="J1" priority="3" numLanes="2" speed="19.44"/>
    <edge id="EB1" from="J1" to="J2" priority="3" numLanes="2" speed="19.44"/>
    <edge id="EB2" from="J2" to="J3" priority="3" numLanes="2" speed="19.44"/>
    <edge id="EB3" from="J3" to="J4" priority="3" numLanes="2" speed="19.44"/>
    <edge id="EB4" from="J4" to="J5" priority="3" numLanes="2" speed="19.44"/>
    <edge id="EB5" from="J5" to="E" priority="3" numLanes="2" speed="19.44"/>
    <edge id="WB0" from="J1" to="W" priority="3" numLanes="2" speed="19.44"/>
    <edge id="WB1" from="J2" to="J1" priority="3" numLanes="2" speed="19.44"/>
    <edge id="WB2" from="J3" to="J2" priority="3" numLanes="2" speed="19.44"/>
    <edge id="WB3" from="J4" to="J3" priority="3" numLanes="2" speed="19.44"/>
    <edge id="WB4" from="J5" to="J4" priority="3" numLanes="2" speed="19.44"/>
    <edge id="WB5" from="E" to="J5" priority="3" numLanes="2" speed="19.44"/>
    <edge id="N1_in" from="N1" to="J1" priority="2" numLanes="1" speed="13.89"/>
    <edge id="N1_out" from="J1" to="N1" priority="2" numLanes="1" speed="13.89"/>
    <edge id="S1_in" from="S1" to="J1" priority="2" numLanes="1" speed="13.89"/>
    <edge id="S1_out" from="J1" to="S1" priority="2" numLanes="1" speed="13.89"/>
    <edge id="N2_in" from="N2" to="J2" priority="2" numLanes="1" speed="13.89"/>
    <edge id="N2_out" from="J2" to="N2" priority="2" numLanes="1" speed="13.89"/>
    <edge id="S2_in" from="S2" to="J2" priority="2" numLanes="1" speed="13.89"/>
    <edge id="S2_out" from="J2" to="S2" priority="2" numLanes="1" speed="13.89"/>
    <edge id="N3_in" from="N3" to="J3" priority="2" numLanes="1" speed="13.89"/>
    <edge id="N3_out" from="J3" to="N3" priority="2" numLanes="1" speed="13.89"/>
    <edge id="S3_in" from="S3" to="J3" priority="2" numLanes="1" speed="13.89"/>
    <edge id="S3_out" from="J3" to="S3" priority="2" numLanes="1" speed="13.89"/>
    <edge id="N4_in" from="N4" to="J4" priority="2" numLanes="1" speed="13.89"/>
    <edge id="N4_out" from="J4" to="N4" priority="2" numLanes="1" speed="13.89"/>
    <edge id="S4_in" from="S4" to="J4" priority="2" numLanes="1" speed="13.89"/>
    <edge id="S4_out" from="J4" to="S4" priority="2" numLanes="1" speed="13.89"/>
    <edge id="N5_in" from="N5" to="J5" priority="2" numLanes="1" speed="13.89"/>
    <edge id="N5_out" from="J5" to="N5" priority="2" numLanes="1" speed="13.89"/>
    <edge id="S5_in" from="S5" to="J5" priority="2" numLanes="1" speed="13.89"/>
    <edge id="S5_out" from="J5" to="S5" priority="2" numLanes="1" speed="13.89"/>
</edges>
