<!DOCTYPE PickedPoints>
<PickedPoints>
 <point x="1" y="2" name="a"/>
</PickedPoints>
