<?xml version="1.0" encoding="UTF-8"?>
<!-- trackwear demo route: the six stops of route ART1, ids equal to the GTFS stop_ids. Each platform
     is 40 m long (the 31.64 m train fits), on the kerb lane (index 0) of the eastbound arterial, centred
     on the nominal chainage in the comment. Positions are lane positions: chainage minus the start of
     the lane, which netconvert sets 7.20 m past each junction node (EB1 starts at 507.20 m, ...). -->
<additional xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/additional_file.xsd">
    <busStop id="ST01" name="ST01" lane="EB0_0" startPos="130.00" endPos="170.00" friendlyPos="false"/>  <!-- chainage 150 m -->
    <busStop id="ST02" name="ST02" lane="EB1_0" startPos="372.80" endPos="412.80" friendlyPos="false"/>  <!-- chainage 900 m -->
    <busStop id="ST03" name="ST03" lane="EB2_0" startPos="322.80" endPos="362.80" friendlyPos="false"/>  <!-- chainage 1600 m -->
    <busStop id="ST04" name="ST04" lane="EB3_0" startPos="322.80" endPos="362.80" friendlyPos="false"/>  <!-- chainage 2350 m -->
    <busStop id="ST05" name="ST05" lane="EB4_0" startPos="372.80" endPos="412.80" friendlyPos="false"/>  <!-- chainage 3100 m -->
    <busStop id="ST06" name="ST06" lane="EB5_0" startPos="372.80" endPos="412.80" friendlyPos="false"/>  <!-- chainage 3900 m -->
</additional>
