<nodes>
    <node id="A" x="0"   y="0"/>
    <node id="B" x="200" y="0"/>
    <node id="C" x="220" y="0"/>
    <node id="D" x="240" y="0"/>
</nodes>
