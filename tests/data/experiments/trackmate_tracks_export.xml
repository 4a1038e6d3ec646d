<?xml version="1.0" encoding="UTF-8"?>
<Tracks nTracks="4" spaceUnits="micron" frameInterval="10.0" timeUnits="min" generationDateTime="Sun, 13 Dec 2026 12:00:00" from="TrackMate v7.11.1">
  <particle nSpots="4">
    <detection t="0" x="155.000000" y="100.000000" z="0.0" />
    <detection t="1" x="154.000000" y="100.000000" z="0.0" />
    <detection t="2" x="153.000000" y="100.000000" z="0.0" />
    <detection t="3" x="152.000000" y="100.000000" z="0.0" />
  </particle>
  <particle nSpots="4">
    <detection t="0" x="100.000000" y="160.000000" z="0.0" />
    <detection t="1" x="100.000000" y="159.333333" z="0.0" />
    <detection t="2" x="100.000000" y="158.666667" z="0.0" />
    <detection t="3" x="100.000000" y="158.000000" z="0.0" />
  </particle>
  <particle nSpots="4">
    <detection t="0" x="25.000000" y="100.000000" z="0.0" />
    <detection t="1" x="25.333333" y="100.000000" z="0.0" />
    <detection t="2" x="25.666667" y="100.000000" z="0.0" />
    <detection t="3" x="26.000000" y="100.000000" z="0.0" />
  </particle>
  <particle nSpots="4">
    <detection t="0" x="100.000000" y="20.000000" z="0.0" />
    <detection t="1" x="100.000000" y="20.166667" z="0.0" />
    <detection t="2" x="100.000000" y="20.333333" z="0.0" />
    <detection t="3" x="100.000000" y="20.500000" z="0.0" />
  </particle>
</Tracks>
