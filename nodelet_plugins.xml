<library path="lib/libtil_nodelets">
  <class name="toa_imu_localization/EstimatorNodelet" type="til::ros_layer::EstimatorNodelet"
         base_class_type="nodelet::Nodelet">
    <description>estimator_node (graph estimator) as a nodelet: /imu0 + /toa -> odometry, path, tf, markers, status</description>
  </class>
  <class name="toa_imu_localization/ToaGeneratorNodelet" type="til::ros_layer::ToaGeneratorNodelet"
         base_class_type="nodelet::Nodelet">
    <description>toa_generator_node as a nodelet: ground truth -> /toa, /toa_truth</description>
  </class>
</library>
