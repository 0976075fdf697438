<?xml version="1.0" encoding="UTF-8"?>
<!-- Fixed-time signal plans, 90 s cycle: arterial green 50 s + yellow 5 s, cross street green 30 s +
     yellow 5 s; left turns permissive ("g"). Link order is netconvert's for these four-arm junctions:
     0-2 from Nk_in, 3-6 from WB (east arm), 7-9 from Sk_in, 10-13 from EB (west arm).
     Offsets staggered so that the train meets different phases at different junctions. -->
<tlLogics xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/tllogic_file.xsd">
    <tlLogic id="J1" type="static" programID="0" offset="0">
        <phase duration="50" state="rrrGGGgrrrGGGg"/>
        <phase duration="5"  state="rrryyyyrrryyyy"/>
        <phase duration="30" state="GGgrrrrGGgrrrr"/>
        <phase duration="5"  state="yyyrrrryyyrrrr"/>
    </tlLogic>
    <tlLogic id="J2" type="static" programID="0" offset="25">
        <phase duration="50" state="rrrGGGgrrrGGGg"/>
        <phase duration="5"  state="rrryyyyrrryyyy"/>
        <phase duration="30" state="GGgrrrrGGgrrrr"/>
        <phase duration="5"  state="yyyrrrryyyrrrr"/>
    </tlLogic>
    <tlLogic id="J3" type="static" programID="0" offset="50">
        <phase duration="50" state="rrrGGGgrrrGGGg"/>
        <phase duration="5"  state="rrryyyyrrryyyy"/>
        <phase duration="30" state="GGgrrrrGGgrrrr"/>
        <phase duration="5"  state="yyyrrrryyyrrrr"/>
    </tlLogic>
    <tlLogic id="J4" type="static" programID="0" offset="10">
        <phase duration="50" state="rrrGGGgrrrGGGg"/>
        <phase duration="5"  state="rrryyyyrrryyyy"/>
        <phase duration="30" state="GGgrrrrGGgrrrr"/>
        <phase duration="5"  state="yyyrrrryyyrrrr"/>
    </tlLogic>
    <tlLogic id="J5" type="static" programID="0" offset="65">
        <phase duration="50" state="rrrGGGgrrrGGGg"/>
        <phase duration="5"  state="rrryyyyrrryyyy"/>
        <phase duration="30" state="GGgrrrrGGgrrrr"/>
        <phase duration="5"  state="yyyrrrryyyrrrr"/>
    </tlLogic>
</tlLogics>
