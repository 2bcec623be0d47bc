"""codesign: co-design of robot hand morphology and control."""
