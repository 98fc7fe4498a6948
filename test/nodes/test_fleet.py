"""``python -m hybrid_nav_ros.nodes.fleet``: bad arguments exit 2 naming the option.

The fleet itself (10 robots for 30 s) is a measurement, run by hand; see its docstring.
"""

import pytest

from hybrid_nav_ros.nodes import fleet


@pytest.mark.parametrize('argv, needle', [
    (['--count', '0'], '--count'), (['--duration', 'nan'], '--duration'),
    (['--domain', '300'], '--domain'),
])
def test_bad_arguments_exit_2_naming_the_option(argv, needle, capsys):
    with pytest.raises(SystemExit) as exit_info:
        fleet.main(argv)
    assert exit_info.value.code == 2 and needle in capsys.readouterr().err


def test_unknown_world_exits_2(capsys):
    assert fleet.main(['--world', 'no_such_world', '--count', '1']) == 2
    assert 'fleet: error' in capsys.readouterr().err
