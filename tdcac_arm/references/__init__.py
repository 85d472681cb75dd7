"""Reference kinds beyond eq. 28 and the quintic: the Trajectory contract (:mod:`.base`), sine
and chirp (:mod:`.periodic`), joint waypoints (:mod:`.waypoints`), samples from a file
(:mod:`.samples`) and end-effector paths (:mod:`.paths`, turned into joint references by
tdcac_arm.ik). The registry of kinds and the file schema are in tdcac_arm.trajectory."""
