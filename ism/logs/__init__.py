"""Real laser data: CARMEN logs (:mod:`~ism.logs.carmen`), ROS bags (:mod:`~ism.logs.bags`, the only
module that imports ``rosbags``, inside its functions), mapping a log (:mod:`~ism.logs.logmap`) and
fitting the beam model to one (:mod:`~ism.logs.calibrate`)."""
