<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypelevel="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>exact</name>
  <version>0.1.0</version>
  <description>ExACT core library (ROS-free): valve models, excavator simulator, bag I/O, ACT policy, model workbench, CAN codec and safety logic.</description>
  <maintainer email="maintainers@exact-robotics.org">ExACT maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-can</exec_depend>
  <exec_depend>python3-cantools</exec_depend>
  <exec_depend>python3-rosbags</exec_depend>
  <exec_depend>python3-torch</exec_depend>
  <exec_depend>ament_index_python</exec_depend>  <!-- exact.resources finds the installed params/ -->
  <exec_depend>exact_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
