<?xml version="1.0" encoding="UTF-8"?>
<!-- trackwear demo route: fixed-time signal plans, 90 s cycle. Arterial green 47 s, yellow 4 s, all-red
     2 s; cross street green 31 s, yellow 4 s, all-red 2 s. Left turns are permissive ("g": yield to
     oncoming traffic). Link indices are netconvert's for these four-arm junctions: 0-2 from Nk_in,
     3-6 from the east arm (WB), 7-9 from Sk_in, 10-13 from the west arm (EB, the train's approach).
     Offsets are staggered so that a train meets different phases at different junctions. -->
<tlLogics xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/tllogic_file.xsd">
    <tlLogic id="J1" type="static" programID="0" offset="0">
        <phase duration="47" state="rrrGGGgrrrGGGg"/>
        <phase duration="4"  state="rrryyyyrrryyyy"/>
        <phase duration="2"  state="rrrrrrrrrrrrrr"/>
        <phase duration="31" state="GGgrrrrGGgrrrr"/>
        <phase duration="4"  state="yyyrrrryyyrrrr"/>
        <phase duration="2"  state="rrrrrrrrrrrrrr"/>
    </tlLogic>
    <tlLogic id="J2" type="static" programID="0" offset="25">
        <phase duration="47" state="rrrGGGgrrrGGGg"/>
        <phase duration="4"  state="rrryyyyrrryyyy"/>
        <phase duration="2"  state="rrrrrrrrrrrrrr"/>
        <phase duration="31" state="GGgrrrrGGgrrrr"/>
        <phase duration="4"  state="yyyrrrryyyrrrr"/>
        <phase duration="2"  state="rrrrrrrrrrrrrr"/>
    </tlLogic>
    <tlLogic id="J3" type="static" programID="0" offset="50">
        <phase duration="47" state="rrrGGGgrrrGGGg"/>
        <phase duration="4"  state="rrryyyyrrryyyy"/>
        <phase duration="2"  state="rrrrrrrrrrrrrr"/>
        <phase duration="31" state="GGgrrrrGGgrrrr"/>
        <phase duration="4"  state="yyyrrrryyyrrrr"/>
        <phase duration="2"  state="rrrrrrrrrrrrrr"/>
    </tlLogic>
    <tlLogic id="J4" type="static" programID="0" offset="10">
        <phase duration="47" state="rrrGGGgrrrGGGg"/>
        <phase duration="4"  state="rrryyyyrrryyyy"/>
        <phase duration="2"  state="rrrrrrrrrrrrrr"/>
        <phase duration="31" state="GGgrrrrGGgrrrr"/>
        <phase duration="4"  state="yyyrrrryyyrrrr"/>
        <phase duration="2"  state="rrrrrrrrrrrrrr"/>
    </tlLogic>
    <tlLogic id="J5" type="static" programID="0" offset="65">
        <phase duration="47" state="rrrGGGgrrrGGGg"/>
        <phase duration="4"  state="rrryyyyrrryyyy"/>
        <phase duration="2"  state="rrrrrrrrrrrrrr"/>
        <phase duration="31" state="GGgrrrrGGgrrrr"/>
        <phase duration="4"  state="yyyrrrryyyrrrr"/>
        <phase duration="2"  state="rrrrrrrrrrrrrr"/>
    </tlLogic>
</tlLogics>
