<?xml version="1.0" encoding="UTF-8"?>
<!-- trackwear demo route: straight 4.2 km arterial (x axis, west to east) with five signalised
     junctions J1..J5 and a 300 m cross street each side. Coordinates in metres. -->
<nodes xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/nodes_file.xsd">
    <node id="W" x="0.00" y="0.00" type="priority"/>
    <node id="J1" x="500.00" y="0.00" type="traffic_light"/>
    <node id="J2" x="1250.00" y="0.00" type="traffic_light"/>
    <node id="J3" x="2000.00" y="0.00" type="traffic_light"/>
    <node id="J4" x="2700.00" y="0.00" type="traffic_light"/>
    <node id="J5" x="3500.00" y="0.00" type="traffic_light"/>
    <node id="E" x="4200.00" y="0.00" type="priority"/>
    <node id="N1" x="500.00" y="300.00" type="priority"/>
    <node id="S1" x="500.00" y="-300.00" type="priority"/>
    <node id="N2" x="1250.00" y="300.00" type="priority"/>
    <node id="S2" x="1250.00" y="-300.00" type="priority"/>
    <node id="N3" x="2000.00" y="300.00" type="priority"/>
    <node id="S3" x="2000.00" y="-300.00" type="priority"/>
    <node id="N4" x="2700.00" y="300.00" type="priority"/>
    <node id="S4" x="2700.00" y="-300.00" type="priority"/>
    <node id="N5" x="3500.00" y="300.00" type="priority"/>
    <node id="S5" x="3500.00" y="-300.00" type="priority"/>
</nodes>
