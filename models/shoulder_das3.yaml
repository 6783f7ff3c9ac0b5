# The DAS3 shoulder and elbow (derived from the Delft Shoulder and Elbow Model), 11 DOF:
# thorax (fixed), clavicle (SC: Y-Z-X), scapula (AC: Y-Z-X), humerus (GH: Y-Z-Y), ulna (HU),
# radius (UR), hand (welded). Tables in das3/ (Apache-2.0, see das3/README.md for provenance,
# frames and conventions). Thorax frame: +X lateral (right), +Y up, +Z posterior.
name: shoulder_das3
description: DAS3 right arm from its CSV tables; 138 muscle elements, scapulothoracic closed chain
format: das3_tables
tables: das3
# DSEM: TS and AI on the thorax ellipsoid as rigid constraints F(P) = 0 (or `penalty`: DAS3's
# compressive contact, k = 2e4 N/m); the conoid as a constant length (or `spring`: DAS3's
# tension-only spring, 80 kN/m), its length taken at the reference posture (default: the
# DAS3 passive equilibrium, VALIDATION.md §1)
scapulothoracic: rigid
conoid: rigid
