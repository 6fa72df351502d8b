<?xml version="1.0"?>
<robot name="r"><link name="base"/><link name="l"/><joint name="j" type="revolute"><parent link="base"/><child link="lð