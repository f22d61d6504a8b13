<connections>
    <connection from="in" to="out" fromLane="0" toLane="0"/>
    <connection from="in" to="out" fromLane="0" toLane="1"/>
    <connection from="in" to="out" fromLane="1" toLane="2"/>
    <connection from="out" to="exit" fromLane="0" toLane="0"/>
    <connection from="out" to="exit" fromLane="1" toLane="0"/>
    <connection from="out" to="exit" fromLane="2" toLane="0"/>
</connections>
