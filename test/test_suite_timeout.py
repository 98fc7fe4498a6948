"""The suite cannot hang (issue 11, item 7): pytest-timeout is active with the thread method."""


def test_every_test_runs_under_a_thread_timeout(request):
    assert request.config.pluginmanager.hasplugin('timeout')
    assert float(request.config.getini('timeout')) > 0
    assert request.config.getini('timeout_method') == 'thread'
