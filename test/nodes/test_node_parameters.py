"""The nodes' one way from a table of defaults to declared ROS parameters (nodes/
node_parameters.py): values with overrides applied, descriptions, list defaults, an unknown
override refused by name, changes to fixed parameters refused."""
import pytest
import rclpy
from rclpy.parameter import Parameter

from fourbar_rig.errors import ConfigError
from fourbar_rig.nodes.node_parameters import declare_from, refuse_fixed

TABLE = {'rate_hz': 1.0, 'topics': ['a', 'b'], 'label': 'x'}


def test_a_table_becomes_declared_parameters_with_the_overrides(context):
    node = rclpy.create_node('np_ok', context=context, parameter_overrides=[
        Parameter('rate_hz', value=5.0), Parameter('topics', value=['c'])])
    try:
        values = declare_from(node, TABLE, lambda name, default: f'[{name}] default {default!r}')
        assert values == {'rate_hz': 5.0, 'topics': ['c'], 'label': 'x'}
        assert node.describe_parameter('rate_hz').description == '[rate_hz] default 1.0'
        assert node.describe_parameter('rate_hz').dynamic_typing
    finally:
        node.destroy_node()
    plain = rclpy.create_node('np_defaults', context=context)
    try:
        assert declare_from(plain, TABLE) == TABLE            # a list default when not set
    finally:
        plain.destroy_node()


def test_an_unknown_override_is_one_error_naming_it_and_the_known_ones(context):
    node = rclpy.create_node('np_bad', context=context, parameter_overrides=[
        Parameter('bogus', value=1), Parameter('use_sim_time', value=False)])
    try:
        with pytest.raises(ConfigError) as err:
            declare_from(node, TABLE)
        assert str(err.value) == ("unknown parameter(s) ['bogus'] for np_bad; known: "
                                  "['label', 'rate_hz', 'topics']")       # rclpy's own pass
    finally:
        node.destroy_node()


def test_changes_to_fixed_parameters_are_refused_by_name():
    refused = refuse_fixed([Parameter('rate_hz', value=2.0), Parameter('rpm', value=300.0)],
                           {'rate_hz', 'label'}, 'are fixed; restart it')
    assert not refused.successful and refused.reason == "['rate_hz'] are fixed; restart it"
    assert refuse_fixed([Parameter('rpm', value=300.0)], {'rate_hz'}, 'x').successful
