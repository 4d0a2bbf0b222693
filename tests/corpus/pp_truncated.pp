<!DOCTYPE PickedPoints>
<PickedPoints>
 <point x="1" y="2"