<!DOCTYPE PickedPoints>
<PickedPoints>
 <DocumentData>
  <DateTime time="16:00:00" date="2026-12-12"/>
  <User name="lab"/>
  <DataFileName name="tibia.ply"/>
  <templateName name=""/>
 </DocumentData>
 <point x="1.25" y="-2" z="3" active="1" name="medial_malleolus"/>
 <point x="4" y="5" z="6" active="0" name="tibial_tuberosity"/>
 <point x="7" y="8" z="9" name="gerdy_tubercle"/>
</PickedPoints>
