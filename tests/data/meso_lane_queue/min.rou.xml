<routes>
    <route id="r" edges="in out exit"/>
    <vehicle id="v0" depart="0" route="r" departLane="free"/>
    <vehicle id="v1" depart="0" route="r" departLane="free"/>
    <vehicle id="v2" depart="0" route="r" departLane="free"/>
    <vehicle id="v3" depart="0" route="r" departLane="free"/>
    <vehicle id="v4" depart="0" route="r" departLane="free"/>
    <vehicle id="v5" depart="0" route="r" departLane="free"/>
    <vehicle id="v6" depart="0" route="r" departLane="free"/>
    <vehicle id="v7" depart="0" route="r" departLane="free"/>
    <vehicle id="v8" depart="0" route="r" departLane="free"/>
    <vehicle id="v9" depart="0" route="r" departLane="free"/>
</routes>
