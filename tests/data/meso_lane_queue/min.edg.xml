<edges>
    <!-- 2 lanes in, 3 lanes out: lane in_0 fans out to out_0 and out_1 -> internal edge :B_0 gets 3 lanes -->
    <edge id="in"   from="A" to="B" numLanes="2" speed="13.89"/>
    <edge id="out"  from="B" to="C" numLanes="3" speed="13.89"/>
    <!-- slow single-lane bottleneck so that traffic backs up onto junction B -->
    <edge id="exit" from="C" to="D" numLanes="1" speed="1"/>
</edges>
