# DAS3 (models/shoulder_das3.yaml) with GH elevation opened for overhead tasks.
#
# Within DAS3's own ranges (das3.osim, coordinates.csv) a frontal-plane abduction stops at
# about 105° of humerothoracic elevation, the clavicle at SC_z = 30° and the humerus at
# GH_z = 84° together (tests/shoulder_posture.rs). The de Groot & Brand rhythm itself, taken
# into DAS3's frames, asks for GH_z 85° at 105° and 112° at 150°. DAS3's ranges are model
# choices, not measured limits: its 2011 version had GH_z ≤ 90° (das3.bio), release 2 has
# ≤ 84°. Opening GH_z alone to 140° lets the 150° task reach 150° in its plane with the
# clavicle kept inside DAS3's SC_z ≤ 30°. Opening SC_z instead (or as well: SC_z ≤ 40° with
# GH_z ≤ 120° also reaches 149.9°) puts the clavicle where DAS3's girdle muscles cannot hold
# it: the slow unloaded abduction then needs up to 8.7 N·m of residual moment at SC_z, against
# 0.23 N·m here. GH_z is measured in DAS3's scapula frame, which is not an anatomical one (at
# the DAS3 equilibrium GH_z is 28.5° with the arm at 14.5° of humerothoracic elevation).
# DAS3's passive joint moments stiffen beyond this range instead, and their small linear term
# (1 N·m/rad) pulls towards the new mid-range.
name: shoulder_das3_overhead
description: DAS3 right arm with GH_z ≤ 140° (overhead tasks)
format: das3_tables
tables: das3
scapulothoracic: rigid
conoid: rigid
ranges_deg:
  GH_z: [-30, 140]
# DAS3's tabulated optimal fibre and tendon slack lengths do not fit its own path geometry
# (at the DAS3 equilibrium the rhomboids' paths are 0.47–0.6 of l_opt + l_ts, the serratus's
# up to 1.49): rescaled here, ratio kept, so that each element's fibre is at its optimal length
# at the equilibrium (OpenSim's Scale rule). Unloaded, the girdle muscles then carry the slow
# abduction without residual moments (largest 0.00 N·m, was 0.23; with 2 kg 10.0, was 17.0).
fibre_lengths: at_reference
